"""A whole simulated dataset: subjects x recordings, RoNIN folders and the four split lists.

Split rule (as in the RoNIN/RIDI benchmarks): ``unseen_fraction`` of the subjects (at least one when there are
two or more) are held out and all their recordings go to ``list_test_unseen.txt``; no recording of theirs is in
train or val. Of the other subjects' recordings, every subject keeps its first in train; of the rest, a
deterministic shuffle gives ``val_fraction`` and ``test_seen_fraction`` of all seen recordings (at least one each
while there are recordings to spare) to val and test_seen, so they hold *other* recordings of training
subjects; the remainder trains. With one recording per subject val / test_seen stay empty (the CLI says so).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from imot.data.errors import DataError
from imot.data.simulator.config import SimConfig
from imot.data.simulator.recording import sequence_name, simulate_recording
from imot.data.simulator.writer import write_ronin
from imot.fileio import atomic_write_text
from imot.progress import progress_items

LISTS = ("train", "val", "test_seen", "test_unseen")


def assign_splits(config: SimConfig) -> dict[str, list[str]]:
    """Sequence names per split (deterministic for the seed)."""
    n = config.subjects
    n_unseen = 0 if n < 2 else max(1, int(round(config.unseen_fraction * n)))
    n_unseen = min(n_unseen, n - 1)
    order = np.random.default_rng([config.seed, 31337]).permutation(n)
    unseen = set(order[:n_unseen].tolist())
    k = config.recordings_per_subject
    splits: dict[str, list[str]] = {s: [] for s in LISTS}
    spare = []
    for subj in range(n):
        names = [sequence_name(subj, r) for r in range(1, k + 1)]
        if subj in unseen:
            splits["test_unseen"] += names
        else:
            splits["train"].append(names[0])
            spare += names[1:]
    n_seen = (n - len(unseen)) * k
    rng = np.random.default_rng([config.seed, 27182])
    spare = [spare[i] for i in rng.permutation(len(spare))]
    n_val = min(len(spare), max(1, int(round(config.val_fraction * n_seen))))
    n_ts = min(len(spare) - n_val, max(1, int(round(config.test_seen_fraction * n_seen))))
    splits["val"] = sorted(spare[:n_val])
    splits["test_seen"] = sorted(spare[n_val:n_val + n_ts])
    splits["train"] = sorted(splits["train"] + spare[n_val + n_ts:])
    return splits


def assign_placements(config: SimConfig, splits: dict[str, list[str]]) -> dict[str, str]:
    """First placement per sequence name under ``placement_plan="balanced"`` (empty under "random": drawn).

    Each split walks through its own shuffle of ``config.placements`` in turn, its recordings in name order, so
    a split of n recordings holds min(n, len(placements)) different placements, each within one recording of
    every other's count. A mid-way change is still drawn per recording (``placement_change_prob``).
    """
    if config.placement_plan != "balanced":
        return {}
    out = {}
    for k, split in enumerate(LISTS):
        order = np.random.default_rng([config.seed, 16180, k]).permutation(len(config.placements))
        for i, name in enumerate(sorted(splits[split])):
            out[name] = config.placements[order[i % len(order)]]
    return out


def simulate_dataset(out_dir: str | Path, config: SimConfig | None = None, progress: bool = False) -> list[Path]:
    """Write every recording and the lists ``list_{train,val,test_seen,test_unseen}.txt``; returns the folders."""
    cfg = config or SimConfig()
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise DataError(out, "output path exists and is not a folder")
    out.mkdir(parents=True, exist_ok=True)
    splits = assign_splits(cfg)
    placement = assign_placements(cfg, splits)
    folders = []
    jobs = [(s, r) for s in range(cfg.subjects) for r in range(1, cfg.recordings_per_subject + 1)]
    for subj, r in progress_items(jobs, "simulate", enabled=progress, unit="rec"):
        rec = simulate_recording(cfg, subj, r, placement=placement.get(sequence_name(subj, r)))
        folders.append(write_ronin(rec, out))
    for split in LISTS:
        names = splits[split]
        atomic_write_text(out / f"list_{split}.txt", "".join(f"{n}\n" for n in names))
    return folders
