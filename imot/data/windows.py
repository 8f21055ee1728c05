"""Windowed training datasets: 1 s windows of global-frame features and velocity targets.

Conventions: docs/design.md#windows-and-targets.

A sequence is prepared once into float32 global features (:func:`imot.data.sequence.global_features`) and its
2-D ground-truth positions; windows are then views into those arrays, extracted a whole batch at a time with
one fancy index (``__getitems__``), so no Python loop runs per sample.

Choices settled here:

* Window target: ``(p[s + T] - p[s]) / (T * dt)`` with ``dt = 1 / rate_hz``, exactly
  :func:`imot.data.sequence.window_velocity`; the largest start is therefore ``N - T - 1``. Per-frame targets
  (sequence models, ``per_frame_targets=True``) are :func:`imot.data.sequence.frame_velocity` of frames
  ``s .. s + T - 1`` (largest start ``N - T``).
* Random shift: each window start moves by an integer in ``[-random_shift, +random_shift]`` and is clipped to
  the valid range, so a shifted window never leaves its sequence.
* Random yaw: one angle per window, uniform in [0, 2 pi), rotates the x-y components of gyro and acc and the
  target together (a rotation about the global z axis leaves gravity and the physics unchanged).
* Randomness is a counter-based hash of ``(seed, epoch, window index)``: the same window gets the same shift
  and yaw whatever the batch size, the number of DataLoader workers or the DDP rank, which keeps a CPU run
  repeatable and a resumed run identical to an uninterrupted one. Call :meth:`WindowDataset.set_epoch`.
* A sequence too short for one window is skipped with a warning naming it; all too short is an error.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from torch.utils.data import Dataset

from imot import rotations
from imot.data.augment import SensorAugment, augment_windows
from imot.data.errors import DataError, warn
from imot.data.sequence import BaseSequence, Sequence, frame_velocity, global_features
from imot.features import ACC, GYRO


@dataclass
class PreparedSequence(BaseSequence):
    """What training and evaluation need from a recording, as plain arrays (also what the cache stores).

    ``features``: (N, 6) float32 global [gyro, acc]; ``pos``: optional (N, 3) float64 ground truth;
    ``ori``: (N, 4) float32 device-to-global orientation (kept for heading alignment at prediction time).
    """

    features: np.ndarray
    pos: np.ndarray | None = None
    ori: np.ndarray | None = None

    @property
    def has_ground_truth(self) -> bool:
        return self.pos is not None


def prepare(seq: Sequence | PreparedSequence) -> PreparedSequence:
    """Global float32 features and ground truth of a sequence (vectorised; a PreparedSequence passes through)."""
    if isinstance(seq, PreparedSequence):
        return seq
    return PreparedSequence(
        name=seq.name,
        rate_hz=float(seq.rate_hz),
        t=np.asarray(seq.t, dtype=np.float64),
        features=global_features(seq),
        pos=None if seq.pos is None else np.asarray(seq.pos, dtype=np.float64),
        ori=np.asarray(seq.ori, dtype=np.float32),
        metadata=dict(seq.metadata),
        source=seq.source,
        warnings=list(seq.warnings),
    )


_MASK64 = np.uint64(0xFFFFFFFFFFFFFFFF)


def _splitmix64(x: np.ndarray) -> np.ndarray:
    """Vectorised SplitMix64 finaliser: a good 64-bit mix for counter-based random numbers."""
    with np.errstate(over="ignore"):
        x = (x + np.uint64(0x9E3779B97F4A7C15)) & _MASK64
        x = ((x ^ (x >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)) & _MASK64
        x = ((x ^ (x >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)) & _MASK64
        return x ^ (x >> np.uint64(31))


def hash_uniform(seed: int, epoch: int, index: np.ndarray, stream: int) -> np.ndarray:
    """Uniform [0, 1) numbers that depend only on (seed, epoch, index, stream)."""
    base = _splitmix64(np.array([(seed * 1_000_003 + epoch) * 8 + stream], dtype=np.uint64))[0]
    with np.errstate(over="ignore"):
        h = _splitmix64(np.asarray(index, dtype=np.uint64) ^ base)
    return (h >> np.uint64(11)).astype(np.float64) / float(1 << 53)


def rotate_yaw(x: np.ndarray, y: np.ndarray, angle: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rotate features (B, 6, T) [gyro, acc] and targets (B, 2) or (B, T, 2) by ``angle`` (B,) about z."""
    x = x.copy()
    per_window = angle[:, None]  # one angle for every frame of a window
    for k in (GYRO.start, ACC.start):  # the xy components of gyro and acc
        x[:, k:k + 2] = rotations.rotate_xy(x[:, k:k + 2], per_window, axis=1)
    y = rotations.rotate_xy(y, angle if y.ndim == 2 else per_window)
    return x, y.astype(np.float32)


class BatchWindows(Dataset):
    """A dataset whose windows come out a batch at a time (``get_batch``): the DataLoader asks for whole batches
    (``__getitems__``), single windows go through the same path."""

    def get_batch(self, indices: np.ndarray | list[int]) -> tuple[np.ndarray, np.ndarray]:
        raise NotImplementedError

    def __getitem__(self, i: int) -> tuple[torch.Tensor, torch.Tensor]:
        x, y = self.get_batch(np.array([i]))
        return torch.from_numpy(x[0]), torch.from_numpy(y[0])

    def __getitems__(self, indices: list[int]) -> tuple[torch.Tensor, torch.Tensor]:
        """Whole-batch extraction for ``torch.utils.data.DataLoader`` (use :func:`collate_batch`)."""
        x, y = self.get_batch(np.asarray(indices))
        return torch.from_numpy(x), torch.from_numpy(y)


class WindowDataset(BatchWindows):
    """Windows ``(x (6, T) float32, y (2,) or (T, 2) float32)`` over a list of sequences with ground truth.

    Args:
        sequences: :class:`Sequence` or :class:`PreparedSequence` objects (all at one sample rate).
        window: T, samples per window.
        stride: samples between consecutive window starts.
        random_shift: +- samples of random start shift (0 = off).
        random_yaw: rotate each window's features and target about z by a random angle.
        per_frame_targets: targets (T, 2) per-frame velocities instead of one (2,) window velocity.
        seed: base seed of the shift, yaw and augmentation hashes.
        augment: random sensor errors per window (:mod:`imot.data.augment`); None = off.
    """

    def __init__(
        self,
        sequences: Iterable[Sequence | PreparedSequence],
        window: int,
        stride: int = 10,
        random_shift: int = 0,
        random_yaw: bool = False,
        per_frame_targets: bool = False,
        seed: int = 0,
        augment: SensorAugment | None = None,
    ) -> None:
        if window < 2:
            raise ValueError(f"window must be at least 2 samples, got {window}")
        if stride < 1:
            raise ValueError(f"stride must be at least 1, got {stride}")
        self.window = int(window)
        self.stride = int(stride)
        self.random_shift = int(random_shift)
        self.random_yaw = bool(random_yaw)
        self.per_frame_targets = bool(per_frame_targets)
        self.seed = int(seed)
        self.augment = augment if augment is not None and augment.active else None
        self.epoch = 0
        self.skipped: list[str] = []
        prepared = [prepare(s) for s in sequences]
        kept = [p for p in prepared if self._long_enough(p)]
        if not kept:
            raise DataError(None, f"no sequence is long enough for one window of {self.window} samples "
                            f"(skipped: {', '.join(self.skipped) or 'none given'})")
        self.names = [p.name for p in kept]
        self.rate_hz = prepared[0].rate_hz
        self._features = np.concatenate([np.ascontiguousarray(p.features, dtype=np.float32) for p in kept])
        self._targets = np.concatenate([self._target_track(p) for p in kept])
        self._index(kept)

    @property
    def _tail(self) -> int:
        """Frames a window needs from its start: window targets read p[s + T], per-frame ones frames < s + T."""
        return self.window if self.per_frame_targets else self.window + 1

    def _long_enough(self, p: PreparedSequence) -> bool:
        """Whether ``p`` holds one window; a short one is skipped with a warning, one without ground truth refused."""
        if p.pos is None:
            raise DataError(p.source or p.name, "recording has no ground-truth position, so it cannot give "
                            "training targets; use it for inference (imot predict) instead")
        if p.n_samples >= self._tail:
            return True
        self.skipped.append(p.name)
        warn(p.source or p.name, f"sequence of {p.n_samples} samples is shorter than one window of {self.window} "
             f"samples ({self.window / p.rate_hz:.2f} s); skipped")
        return False

    def _target_track(self, p: PreparedSequence) -> np.ndarray:
        """Per-frame velocities (float32), or the 2-D positions the window velocities are differenced from."""
        if self.per_frame_targets:
            return frame_velocity(p.pos, p.t).astype(np.float32)
        return np.asarray(p.pos[:, :2], dtype=np.float64)

    def _index(self, kept: list[PreparedSequence]) -> None:
        """Window starts over the concatenated sequences: each window's sequence and global start, and each
        sequence's first frame and largest valid start (the bounds of the random shift)."""
        lengths = np.array([p.n_samples for p in kept], dtype=np.int64)
        self._lo = np.concatenate([[0], np.cumsum(lengths)[:-1]]).astype(np.int64)  # first global frame
        self._hi = self._lo + lengths - self._tail  # largest valid global start
        local = [np.arange(0, n - self._tail + 1, self.stride, dtype=np.int64) for n in lengths]
        self._seq = np.concatenate([np.full(s.shape, k, dtype=np.int64) for k, s in enumerate(local)])
        self._start = np.concatenate([s + lo for s, lo in zip(local, self._lo, strict=True)])  # global starts
        self._inv_tdt = np.array([p.rate_hz / self.window for p in kept], dtype=np.float64)
        self._arange_t = np.arange(self.window, dtype=np.int64)

    def __len__(self) -> int:
        return int(self._start.shape[0])

    def set_epoch(self, epoch: int) -> None:
        """New shifts and yaws each epoch (deterministic in seed and epoch)."""
        self.epoch = int(epoch)

    def starts(self, indices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(sequence number, start within that sequence) of windows ``indices`` after the random shift."""
        idx = np.asarray(indices, dtype=np.int64)
        g = self._global_starts(idx)
        k = self._seq[idx]
        return k, g - self._lo[k]

    def _global_starts(self, idx: np.ndarray) -> np.ndarray:
        g = self._start[idx]
        if self.random_shift > 0:
            u = hash_uniform(self.seed, self.epoch, idx, stream=1)
            shift = np.floor(u * (2 * self.random_shift + 1)).astype(np.int64) - self.random_shift
            k = self._seq[idx]
            g = np.clip(g + shift, self._lo[k], self._hi[k])
        return g

    def get_batch(self, indices: np.ndarray | list[int]) -> tuple[np.ndarray, np.ndarray]:
        """Features (B, 6, T) float32 and targets (B, 2) or (B, T, 2) float32 for window ``indices``."""
        idx = np.asarray(indices, dtype=np.int64)
        if idx.size and (idx.min() < 0 or idx.max() >= len(self)):
            raise IndexError(f"window index out of range 0..{len(self) - 1}")
        g = self._global_starts(idx)
        frames = g[:, None] + self._arange_t[None, :]  # (B, T)
        x = self._features[frames].transpose(0, 2, 1)  # (B, 6, T)
        if self.per_frame_targets:
            y = self._targets[frames]  # (B, T, 2)
        else:
            k = self._seq[idx]
            y = ((self._targets[g + self.window] - self._targets[g]) * self._inv_tdt[k][:, None]).astype(np.float32)
        if self.random_yaw:
            angle = hash_uniform(self.seed, self.epoch, idx, stream=2) * (2.0 * math.pi)
            x, y = rotate_yaw(x, y, angle)
        if self.augment is not None:
            x = augment_windows(x, self.augment, lambda stream: hash_uniform(self.seed, self.epoch, idx, stream))
        return np.ascontiguousarray(x, dtype=np.float32), np.ascontiguousarray(y, dtype=np.float32)


def collate_batch(batch: Any) -> tuple[torch.Tensor, torch.Tensor]:
    """``collate_fn`` for a DataLoader over a :class:`WindowDataset`: batches already arrive stacked."""
    if isinstance(batch, tuple) and len(batch) == 2 and isinstance(batch[0], torch.Tensor):
        return batch
    xs, ys = zip(*batch, strict=True)
    return torch.stack(xs), torch.stack(ys)
