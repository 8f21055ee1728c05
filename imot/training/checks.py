"""Value ranges of the training and window settings (and the device and model config), checked before a run starts.

The config dataclasses type-check ``--set`` values; these checks add the documented ranges, so that a negative
learning rate, a zero stride or a NaN time budget is refused with the key's name instead of training on
something other than what was asked (a negative budget used to mean "no budget", a stride of 0 the default).
Fields not listed here (new ones included) are left to their own code.
"""

from __future__ import annotations

import math
import re
from typing import Any

from imot.errors import UsageError

SEED_MAX = 2**32 - 1
_DEVICE = re.compile(r"^(auto|cpu|mps|cuda(:\d+)?)$")


def _finite(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(float(v))


#: key -> (test, what the value must be)
TRAIN_RULES: dict[str, tuple[Any, str]] = {
    "epochs": (lambda v: _finite(v) and v >= 1, "an integer >= 1"),
    "lr": (lambda v: _finite(v) and v > 0, "a finite number > 0"),
    "batch_size": (lambda v: _finite(v) and v >= 1, "an integer >= 1"),
    "weight_decay": (lambda v: _finite(v) and v >= 0, "a finite number >= 0"),
    "scheduler_factor": (lambda v: _finite(v) and 0 < v < 1, "a number in (0, 1)"),
    "scheduler_patience": (lambda v: _finite(v) and v >= 0, "an integer >= 0"),
    "early_stopping": (lambda v: _finite(v) and v >= 0, "an integer >= 0 (0 = never)"),
    "monitor": (lambda v: v in ("val_loss", "val_mse"), "'val_loss' or 'val_mse'"),
    "time_budget_min": (lambda v: _finite(v) and v >= 0, "a finite number of minutes >= 0 (0 = none)"),
    "seed": (lambda v: _finite(v) and 0 <= v <= SEED_MAX, f"an integer in [0, {SEED_MAX}]"),
    "device": (lambda v: isinstance(v, str) and bool(_DEVICE.match(v)), "auto, cpu, cuda, cuda:N or mps"),
    "num_workers": (lambda v: _finite(v) and v >= 0, "an integer >= 0"),
    "threads": (lambda v: _finite(v) and v >= 0, "an integer >= 0 (0 = torch's default)"),
    "grad_clip": (lambda v: _finite(v) and v >= 0, "a finite number >= 0 (0 = off)"),
    "warmup_steps": (lambda v: _finite(v) and v >= 0, "an integer >= 0 (0 = no warm-up)"),
    "budget_clock": (lambda v: v in ("wall", "cpu"), "'wall' or 'cpu'"),
    "max_train_batches": (lambda v: _finite(v) and v >= 0, "an integer >= 0 (0 = all)"),
    "max_val_batches": (lambda v: _finite(v) and v >= 0, "an integer >= 0 (0 = all)"),
}
WINDOW_RULES: dict[str, tuple[Any, str]] = {
    "window_s": (lambda v: _finite(v) and v > 0, "a finite number of seconds > 0"),
    "stride": (lambda v: _finite(v) and v >= 1, "an integer >= 1"),
    "eval_stride": (lambda v: _finite(v) and v >= 1, "an integer >= 1"),
    "random_shift": (lambda v: _finite(v) and v >= 0, "an integer >= 0"),
    "acc_gain_range": (lambda v: _finite(v) and v >= 1, "a finite number >= 1 (gains in [1/r, r]; 1 = off)"),
    "gyro_gain_range": (lambda v: _finite(v) and v >= 1, "a finite number >= 1 (gains in [1/r, r]; 1 = off)"),
    "acc_bias": (lambda v: _finite(v) and v >= 0, "a finite number of m/s^2 >= 0 (0 = off)"),
    "gyro_bias": (lambda v: _finite(v) and v >= 0, "a finite number of rad/s >= 0 (0 = off)"),
    "gravity_tilt_deg": (lambda v: _finite(v) and 0 <= v <= 45, "a number of degrees in [0, 45] (0 = off)"),
}


def _check(obj: Any, rules: dict[str, tuple[Any, str]], prefix: str) -> None:
    for key, (test, what) in rules.items():
        if not hasattr(obj, key):
            continue
        value = getattr(obj, key)
        if not test(value):
            raise UsageError(f"{prefix}{key} must be {what}, got {value!r}")


def check_train_config(train: Any, prefix: str = "train.") -> None:
    """Raise :class:`UsageError` naming the first training setting outside its range."""
    _check(train, TRAIN_RULES, prefix)


def check_window_config(window: Any, prefix: str = "data.window.") -> None:
    _check(window, WINDOW_RULES, prefix)


def check_device(name: str, option: str = "--device") -> None:
    """A CUDA device asked for on a machine without one: refused now, not after the data are read."""
    if not name.strip().startswith("cuda"):
        return
    import torch

    if not torch.cuda.is_available():
        raise UsageError(f"{option} {name}: no CUDA GPU is available here; use cpu or auto")


def check_model_config(config: Any) -> None:
    """A model config's own ``validate()`` (where it has one), its refusal raised as a :class:`UsageError`.

    The model would run the same check when it is built, after the data are read and inside training, where a
    ``ValueError`` is no longer known to come from a setting.
    """
    validate = getattr(config, "validate", None)
    if validate is None:
        return
    try:
        validate()
    except UsageError:
        raise
    except ValueError as exc:
        raise UsageError(str(exc)) from exc


def check_run_config(cfg: Any) -> None:
    """The training, window, device and model settings of a :class:`~imot.training.config.RunConfig`."""
    from imot.training.config import build_model_config

    check_train_config(cfg.train)
    check_window_config(cfg.data.window)
    share = cfg.data.mix_share
    if cfg.data.mix_list and not (_finite(share) and 0 < share < 1):
        raise UsageError(f"data.mix_share must be a number in (0, 1) (the share of mixed-in training windows), "
                         f"got {share!r}")
    if cfg.data.mix_list and not cfg.data.mix_root:
        raise UsageError("data.mix_list needs data.mix_root, the folder its names are under")
    check_device(cfg.train.device)
    check_model_config(build_model_config(cfg))
