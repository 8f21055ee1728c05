"""The few-recordings recipe: iMoT (i) with sensor augmentation on the user's recordings, optionally pre-trained
on simulated walks first; predictions then average over turns about gravity (``--tta-rotations 4``).

Measured on the shared OxIOD files (docs/results/robustness, 3 seeds, 2 training walks, 3 CPU-minutes): without
test-time turn averaging, simulator pre-training (version 1) helped (test ATE 2.20 m against 3.55 m from random
weights); with it, the network trained on the two walks alone is better (0.80 m against 1.21 m, and on the
validation walk 0.91 against 1.08 m). Rerun on the simulator's versions 3, 4 and 5 with four turns, random
weights 0.82 m on the test walks, pre-training 1.18 (version 3), 1.43 (version 4) and 0.99 (version 5); on the
validation walk 0.87, 0.89, 0.71 and 0.83: no start is better on both lists. Mixing the simulated walks into the
training instead (co-training, ``data.mix_*``; from random weights or from the pre-training) is worse still on
both lists (test ATE 1.77 m with four turns at half the windows simulated, 1.33 m from the pre-training); only
simulated held walks at the real walker's pace mixed in help, on the test walks with turns (0.59 against 0.72 m at
6 CPU-minutes) and not on the validation walk (1.04 against 0.87 m at 3). So the default trains on the user's
recordings only and ``pretrain=True`` adds the simulator steps. With them the recipe is three steps, each reused
when a rerun finds it finished (an interrupted step resumes):

1. ``OUT/sim``: ``sim_subjects`` simulated people walking ``sim_minutes`` each with every placement the
   simulator knows, at the rate of the user's recordings (their device models differ in noise, bias and scale).
2. ``OUT/pretrain``: iMoT configuration i (:data:`IMOT_I`, the best iMoT of the decoder study) trained on them
   with sensor augmentation (:data:`SENSOR_AUGMENT`), for ``pretrain_budget_min``.
3. ``OUT/network``: the same network started from the pre-trained weights (``train.init_from``; the last
   checkpoint: the best on the simulated validation walks was far worse on a real one, 27.0 against 6.13 m
   ATE on OxIOD's validation walk) and trained on
   the user's lists for ``finetune_budget_min`` at ``finetune_lr``. Its best checkpoint is the recipe's network
   (``imot predict --run OUT/network --tta-rotations 4``).

Without pre-training only ``OUT/network`` is made: trained on the user's lists for ``finetune_budget_min`` at the
study's learning rate (1e-3 with warm-up).

Budgets are on the CPU clock (``train.budget_clock=cpu``) unless a GPU is used, so a shared machine gives the
same training as an idle one.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from imot.config import DataConfig
from imot.fileio import atomic_write_json

#: iMoT configuration i at the decoder study's size and training settings (docs/results/decoder_study): the
#: ``compact-i`` preset spelt out (the same network and training; tests/test_training.py checks it), kept as
#: overrides of preset ``i`` so the recipe's run folders record what they recorded before that preset existed.
IMOT_I = ["model.ffn=512", "model.n_particles=16", "model.dropout=0.0", "model.norm=pre",
          "model.content_init=flatten", "model.refine_input=content_pos", "model.aux_loss=true",
          "model.dsm_input=content", "model.anchors=encoder", "model.particle_init=0.5"]
IMOT_I_TRAIN = ["train.lr=1e-3", "train.warmup_steps=300", "train.grad_clip=1.0"]
#: Sensor augmentation (imot.data.augment): another phone's gains, biases and orientation tilt.
SENSOR_AUGMENT = ["data.window.acc_gain_range=2.0", "data.window.gyro_gain_range=1.25", "data.window.acc_bias=0.2",
                  "data.window.gyro_bias=0.05", "data.window.gravity_tilt_deg=5"]


@dataclass
class RecipeConfig:
    data: DataConfig  # the user's recordings: format, root, train_list, val_list
    out: Path
    sim_subjects: int = 24
    sim_minutes: float = 4.0
    pretrain_budget_min: float = 10.0
    finetune_budget_min: float = 5.0
    finetune_lr: float = 3e-4
    pretrain: bool = False  # simulator pre-training first (see the module docstring for why it is off)
    seed: int = 0
    device: str = "auto"
    threads: int = 0
    progress: bool = True
    overrides: list[str] = field(default_factory=list)  # extra train.* / data.* for both trainings


def _budget(cfg: RecipeConfig, minutes: float) -> list[str]:
    clock = "cpu" if cfg.device in ("cpu", "auto") else "wall"
    return [f"train.time_budget_min={minutes}", f"train.budget_clock={clock}", f"train.seed={cfg.seed}",
            f"train.device={cfg.device}", f"train.threads={cfg.threads}", f"train.progress={cfg.progress}"]


def data_rate(data: DataConfig) -> float:
    """The sample rate of the user's first training recording (the simulated walks are made at it)."""
    from imot.training.data import load_split

    return round(float(load_split(data, data.train_list)[0].rate_hz), 3)  # the measured rate, to 1 mHz


def simulate(cfg: RecipeConfig, rate_hz: float) -> Path:
    from imot.data.simulator import SimConfig, simulate_dataset
    from imot.fileio import atomic_write_text

    sim = cfg.out / "sim"
    if (sim / "pretrain_train.txt").exists():
        return sim
    sc = SimConfig(subjects=cfg.sim_subjects, minutes_per_subject=cfg.sim_minutes, recordings_per_subject=4,
                   rate_hz=rate_hz, seed=cfg.seed)
    simulate_dataset(sim, sc, progress=cfg.progress)
    splits = ("train", "test_seen", "test_unseen")  # pre-training uses every walk but the validation ones
    names = [n for s in splits for n in (sim / f"list_{s}.txt").read_text().split()]
    atomic_write_text(sim / "pretrain_train.txt", "".join(f"{n}\n" for n in names))
    return sim


def _train(out: Path, data: DataConfig, overrides: list[str]) -> Path:
    from imot.training.config import resolve_run_config
    from imot.training.engine import train

    if (out / "summary.json").exists():
        return out
    cfg = resolve_run_config("imot", "i", overrides, data=data)
    return train(cfg, out, resume=(out / "config.json").exists())


def run_recipe(cfg: RecipeConfig) -> dict[str, Path]:
    """Train the recipe's network (after simulating and pre-training when ``cfg.pretrain``); returns the folders."""
    if not cfg.pretrain:
        net = _train(cfg.out / "network", cfg.data, IMOT_I + IMOT_I_TRAIN + SENSOR_AUGMENT
                     + _budget(cfg, cfg.finetune_budget_min) + cfg.overrides)
        atomic_write_json(cfg.out / "recipe.json", {"network": str(net), "pretrained": False})
        return {"network": net}
    sim = simulate(cfg, data_rate(cfg.data))
    sim_data = DataConfig(format="ronin", root=str(sim), train_list=str(sim / "pretrain_train.txt"),
                          val_list=str(sim / "list_val.txt"), cache_dir=cfg.data.cache_dir)
    pre = _train(cfg.out / "pretrain", sim_data,
                 IMOT_I + IMOT_I_TRAIN + SENSOR_AUGMENT + _budget(cfg, cfg.pretrain_budget_min) + cfg.overrides)
    ft_over = [*IMOT_I, *IMOT_I_TRAIN, *SENSOR_AUGMENT, f"train.lr={cfg.finetune_lr}",
               f"train.init_from={(pre / 'checkpoint_last.pt').resolve()}",
               *_budget(cfg, cfg.finetune_budget_min), *cfg.overrides]
    ft = _train(cfg.out / "network", cfg.data, ft_over)
    summary = {"sim": str(sim), "pretrain": str(pre), "network": str(ft), "pretrained": True}
    atomic_write_json(cfg.out / "recipe.json", summary)
    return {"sim": sim, "pretrain": pre, "network": ft}
