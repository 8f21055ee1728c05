"""Typed training configuration and the resolution of a run's full config (model + data + training).

Defaults follow the paper (docs/design.md#training): Adam, lr 1e-4, batch 128, the best-validation checkpoint kept;
ReduceLROnPlateau and early stopping as RoNIN trains its networks. A model's registration may bring its own
training and window defaults, and each of its presets more (:func:`imot.models.registry.register_model`); the
precedence of a setting is: generic default (or the ``train`` / ``data`` given) < the model's registration < its
preset's < ``--set`` / command-line flag. They are resolved once, in :func:`resolve_run_config`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

from imot.config import DataConfig, apply_overrides, from_dict, to_dict

#: Training settings model configs once carried, which a stored run config's ``model_config`` may still hold
#: (their values are in its ``train`` / ``data.window`` too): key -> where the setting lives now.
MOVED_MODEL_KEYS = {
    "lr": "train.lr",
    "batch_size": "train.batch_size",
    "grad_clip": "train.grad_clip",
    "warmup_steps": "train.warmup_steps",
    "weight_decay": "train.weight_decay",
    "epochs": "train.epochs",
    "lr_plateau_factor": "train.scheduler_factor",
    "lr_plateau_patience": "train.scheduler_patience",
    "early_stop_patience": "train.early_stopping",
    "monitor": "train.monitor",
    "window_s": "data.window.window_s",
    "stride": "data.window.stride",
}

#: Data settings this version no longer has -> why; a stored run config's are dropped, a ``--set`` is refused.
REMOVED_DATA_KEYS = {
    "rate_hz": "it was never read: the sample rate is measured from the training data (and stored as the run's "
               "rate_hz)",
}

#: Fields that may differ when a run is resumed (they change how, not what, is trained).
RESUMABLE_KEYS = {
    "train": {"epochs", "time_budget_min", "budget_clock", "device", "num_workers", "threads", "progress", "amp"},
    "data": {"root", "mix_root", "cache_dir", "skip_missing"},
}


@dataclass
class TrainConfig:
    epochs: int = 100
    lr: float = 1e-4
    batch_size: int = 128
    weight_decay: float = 0.0
    scheduler_factor: float = 0.1  # ReduceLROnPlateau factor
    scheduler_patience: int = 10  # epochs without improvement before the lr drops
    early_stopping: int = 30  # epochs without improvement before training stops (0 = never)
    monitor: str = "val_loss"  # "val_loss" (the model's own loss) or "val_mse" (MSE of "vel")
    time_budget_min: float = 0.0  # time budget of this session [min] (0 = none), on the budget_clock
    budget_clock: str = "wall"  # "wall" (elapsed time) or "cpu" (this process's CPU time: fair on a shared machine)
    seed: int = 0
    device: str = "auto"  # auto | cpu | cuda | cuda:N
    amp: bool = False  # bf16 autocast
    num_workers: int = 0  # DataLoader worker processes
    threads: int = 0  # torch intra-op CPU threads (0 = torch's default; under torchrun on CPU: cores / local ranks)
    grad_clip: float = 0.0  # max gradient norm (0 = off)
    warmup_steps: int = 0  # linear learning-rate warm-up over the first N optimiser steps (0 = off)
    max_train_batches: int = 0  # cap on batches per epoch (0 = all), for quick runs
    max_val_batches: int = 0
    ddp_find_unused: bool = False  # DDP find_unused_parameters, for models with conditional branches
    progress: bool = True  # tqdm bar (rank 0 only)
    init_from: str = ""  # checkpoint whose weights start the run (fine-tuning); same architecture only


@dataclass
class RunConfig:
    """Everything a run folder's ``config.json`` holds; ``model_config`` is the model's dataclass as a dict."""

    model: str = "imot"
    preset: str | None = None
    model_config: dict[str, Any] = field(default_factory=dict)
    train: TrainConfig = field(default_factory=TrainConfig)
    data: DataConfig = field(default_factory=DataConfig)
    window: int = 0  # T in samples, resolved from window_s and the data's rate
    rate_hz: float = 0.0


def split_overrides(overrides: list[str] | None) -> tuple[list[str], list[str], list[str]]:
    """Sort ``key=value`` overrides into (model, train, data); a bare key is a training key."""
    model, train, data = [], [], []
    for item in overrides or []:
        key = item.split("=", 1)[0].strip()
        if key.startswith("model."):
            model.append(item.strip()[len("model."):])
        elif key.startswith("data."):
            data.append(item.strip()[len("data."):])
        elif key.startswith("train."):
            train.append(item.strip()[len("train."):])
        else:
            train.append(item.strip())
    return model, train, data


def _keys(overrides: list[str]) -> set[str]:
    return {o.split("=", 1)[0].strip() for o in overrides}


def _with_defaults(cfg: Any, defaults: dict[str, Any], explicit: set[str]) -> Any:
    """A copy of ``cfg`` with each default applied (as the field's type) unless the user set that key."""
    values = {k: type(getattr(cfg, k))(v) for k, v in defaults.items() if k not in explicit}
    return dataclasses.replace(cfg, **values)


def _refuse_removed_keys(spec: Any, model_overrides: list[str], data_overrides: list[str]) -> None:
    """Say where a moved setting lives (``model.lr=...``) or why a removed one went, instead of "unknown key"."""
    fields = {f.name for f in dataclasses.fields(spec.config_cls)}
    for key in _keys(model_overrides):
        if key in MOVED_MODEL_KEYS and key not in fields:
            raise ValueError(f"model.{key} is not a setting of model {spec.name!r}: it is a training setting, "
                             f"set it as {MOVED_MODEL_KEYS[key]}=...")
    for key in _keys(data_overrides):
        if key in REMOVED_DATA_KEYS:
            raise ValueError(f"data.{key} is no longer a setting: {REMOVED_DATA_KEYS[key]}")


def resolve_run_config(
    model: str,
    preset: str | None = None,
    overrides: list[str] | None = None,
    data: DataConfig | None = None,
    train: TrainConfig | None = None,
) -> RunConfig:
    """Model config (preset + ``model.*``), data config (``data.*``) and training config (the rest).

    The model's registered training and window defaults (its preset's over its own) replace the generic ones,
    except for keys the overrides set.
    """
    from imot.models.registry import get_model_spec, model_config

    spec = get_model_spec(model)
    m_over, t_over, d_over = split_overrides(overrides)
    _refuse_removed_keys(spec, m_over, d_over)
    mcfg = apply_overrides(model_config(model, preset), m_over)
    tcfg = _with_defaults(train or TrainConfig(), spec.training_defaults(preset), _keys(t_over))
    tcfg = apply_overrides(tcfg, t_over)
    dcfg = data or DataConfig()
    window_explicit = {k[len("window."):] for k in _keys(d_over) if k.startswith("window.")}
    win = _with_defaults(dcfg.window, spec.window_defaults, window_explicit)
    dcfg = apply_overrides(dataclasses.replace(dcfg, window=win), d_over)
    return RunConfig(model=model, preset=preset, model_config=to_dict(mcfg), train=tcfg, data=dcfg)


def without_removed_keys(d: dict[str, Any]) -> dict[str, Any]:
    """A stored run config without the keys this version no longer has, so older run folders still load.

    Those are the training settings a model config once carried (:data:`MOVED_MODEL_KEYS`, dropped only where
    the model's config class no longer declares them): the stored ``train`` and ``data.window`` hold the values
    the run used, so nothing it trained with is lost; and :data:`REMOVED_DATA_KEYS`, which nothing ever read.
    """
    if not isinstance(d, dict):
        return d
    out = dict(d)
    data = out.get("data")
    if isinstance(data, dict) and any(k in REMOVED_DATA_KEYS for k in data):
        out["data"] = {k: v for k, v in data.items() if k not in REMOVED_DATA_KEYS}
    mc = out.get("model_config")
    if isinstance(mc, dict) and any(k in MOVED_MODEL_KEYS for k in mc):
        from imot.models.registry import models

        spec = models().get(str(out.get("model")))
        if spec is not None:
            fields = {f.name for f in dataclasses.fields(spec.config_cls)}
            out["model_config"] = {k: v for k, v in mc.items() if k in fields or k not in MOVED_MODEL_KEYS}
    return out


def run_config_to_dict(cfg: RunConfig) -> dict[str, Any]:
    return to_dict(cfg)


def run_config_from_dict(d: dict[str, Any]) -> RunConfig:
    """The typed config of a stored run config dict (older ones included, see :func:`without_removed_keys`)."""
    return from_dict(RunConfig, without_removed_keys(d))


def build_model_config(cfg: RunConfig) -> Any:
    """The model's typed config object from a run config."""
    from imot.models.registry import get_model_spec

    return from_dict(get_model_spec(cfg.model).config_cls, cfg.model_config)


def config_differences(stored: dict[str, Any], new: dict[str, Any]) -> list[str]:
    """Dotted keys where two run configs differ in what is trained (resumable keys ignored)."""
    diffs: list[str] = []

    def walk(a: Any, b: Any, prefix: str) -> None:
        if isinstance(a, dict) and isinstance(b, dict):
            for k in sorted(set(a) | set(b)):
                top = prefix.split(".")[0] if prefix else k
                if prefix and "." not in prefix and k in RESUMABLE_KEYS.get(top, set()):
                    continue
                walk(a.get(k), b.get(k), f"{prefix}.{k}" if prefix else k)
        elif a != b and not (isinstance(a, list | tuple) and isinstance(b, list | tuple) and list(a) == list(b)):
            diffs.append(f"{prefix}: {a!r} (run folder) != {b!r} (now)")

    walk(stored, new, "")
    return diffs
