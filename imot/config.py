"""Typed configuration: dataclasses, named presets, and ``key=value`` overrides from the command line.

Every config is a (possibly nested) dataclass. :func:`apply_overrides` takes strings such as
``model.heads=4`` or ``train.lr=3e-4`` and converts each value to the field's declared type, so a typo or a
wrong type is an error naming the key rather than a silently ignored setting.
"""

from __future__ import annotations

import dataclasses
import json
import types
import typing
from dataclasses import dataclass, field
from typing import Any, TypeVar

C = TypeVar("C")


@dataclass
class WindowConfig:
    """How sequences become training windows (docs/design.md#windows-and-targets)."""

    window_s: float = 1.0  # T = window_s * rate (200 at 200 Hz, 100 at 100 Hz)
    stride: int = 10  # training stride [samples]
    random_shift: int = 5  # +- samples of random shift per window (training only)
    random_yaw: bool = True  # rotate features and target about z (training only)
    per_frame_targets: bool = False  # sequence models: a velocity per frame instead of per window
    eval_stride: int = 10  # stride when predicting whole sequences
    # sensor augmentation of training windows (imot.data.augment); the defaults are off
    acc_gain_range: float = 1.0  # accelerometer gain log-uniform in [1/r, r]
    gyro_gain_range: float = 1.0  # gyroscope gain log-uniform in [1/r, r]
    acc_bias: float = 0.0  # max constant accelerometer bias [m/s^2]
    gyro_bias: float = 0.0  # max constant gyroscope bias [rad/s]
    gravity_tilt_deg: float = 0.0  # max tilt of the orientation's vertical [deg]

    def window_samples(self, rate_hz: float) -> int:
        return int(round(self.window_s * rate_hz))


@dataclass
class DataConfig:
    format: str = "ronin"
    root: str = ""
    train_list: str = ""
    val_list: str = ""
    skip_missing: bool = False
    cache_dir: str = ".imot_cache"
    reader_options: dict[str, Any] = field(default_factory=dict)
    window: WindowConfig = field(default_factory=WindowConfig)
    # co-training (imot.data.mixed): windows of a second dataset (e.g. simulated walks) mixed into every
    # training epoch, mix_share of its windows; the validation list stays the first dataset's. Off when mix_list
    # is empty.
    mix_format: str = "ronin"
    mix_root: str = ""
    mix_list: str = ""
    mix_share: float = 0.5


def _convert(value: str, tp: Any, key: str) -> Any:
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if value.lower() in ("none", "null"):
            return None
        return _convert(value, args[0], key)
    if tp is bool:
        low = value.lower()
        if low in ("1", "true", "yes", "on"):
            return True
        if low in ("0", "false", "no", "off"):
            return False
        raise ValueError(f"{key}: expected a boolean, got {value!r}")
    if tp in (int, float, str):
        try:
            return tp(value)
        except ValueError:
            raise ValueError(f"{key}: expected {tp.__name__}, got {value!r}") from None
    if origin in (list, tuple, dict) or tp in (list, tuple, dict):
        return _convert_container(value, tp, key)
    if typing.get_origin(tp) is typing.Literal:
        if value not in typing.get_args(tp):
            raise ValueError(f"{key}: expected one of {typing.get_args(tp)}, got {value!r}")
        return value
    try:
        return json.loads(value)
    except json.JSONDecodeError:
        raise ValueError(f"{key}: expected a JSON value, got {value!r}") from None


def _element_ok(v: Any, tp: Any) -> bool:
    if tp is Any or tp is typing.Any:
        return True
    if tp is float:
        return isinstance(v, int | float) and not isinstance(v, bool)
    if tp is int:
        return isinstance(v, int) and not isinstance(v, bool)
    if tp in (str, bool):
        return isinstance(v, tp)
    return True  # nested generics: left to the config's own code


def _convert_container(value: str, tp: Any, key: str) -> Any:
    """A JSON list (for list / tuple fields) or object (dict fields) whose elements have the declared type."""
    origin = typing.get_origin(tp) or tp
    kind = "object" if origin is dict else "list"
    example = '{"key": 1}' if origin is dict else "[64, 128]"
    try:
        parsed = json.loads(value)
    except json.JSONDecodeError:
        raise ValueError(f"{key}: expected a JSON {kind} such as {example}, got {value!r}") from None
    if not isinstance(parsed, dict if origin is dict else list):
        raise ValueError(f"{key}: expected a JSON {kind} such as {example}, got {value!r}")
    args = [a for a in typing.get_args(tp) if a is not Ellipsis]
    if origin is dict:
        vt = args[1] if len(args) == 2 else Any
        bad = [k for k, v in parsed.items() if not _element_ok(v, vt)]
    else:
        if origin is tuple and len(args) > 1 and Ellipsis not in typing.get_args(tp):
            if len(parsed) != len(args):
                raise ValueError(f"{key}: expected a list of {len(args)} values, got {value!r}")
            bad = [v for v, a in zip(parsed, args, strict=True) if not _element_ok(v, a)]
        else:
            et = args[0] if args else Any
            bad = [v for v in parsed if not _element_ok(v, et)]
    if bad:
        names = ", ".join(getattr(a, "__name__", str(a)) for a in args) or "values"
        raise ValueError(f"{key}: expected a JSON {kind} of {names}, got {value!r} (bad element {bad[0]!r})")
    return tuple(parsed) if origin is tuple else parsed


def _dict_value(text: str) -> Any:
    """A dict entry's value: JSON (numbers, true/false, null, quoted strings), else the text itself."""
    try:
        return json.loads(text)
    except ValueError:
        return text


def apply_overrides(cfg: C, overrides: list[str] | None) -> C:
    """Return a copy of ``cfg`` with ``dotted.key=value`` overrides applied, type-checked."""
    cfg = dataclasses.replace(cfg)  # shallow copy of the root
    for item in overrides or []:
        if "=" not in item:
            raise ValueError(f"override {item!r} is not of the form key=value")
        key, value = item.split("=", 1)
        parts = key.strip().split(".")
        obj: Any = cfg
        for p in parts[:-1]:
            if not dataclasses.is_dataclass(obj) or p not in {f.name for f in dataclasses.fields(obj)}:
                raise ValueError(f"unknown config key {key!r}")
            if isinstance(getattr(obj, p), dict):
                break
            child = dataclasses.replace(getattr(obj, p))
            setattr(obj, p, child)
            obj = child
        if isinstance(getattr(obj, parts[-2], None) if len(parts) > 1 else None, dict):
            # a free-form dict field (reader options): data.reader_options.orientation=device sets one entry
            if len(parts) < 2 or parts[-2] not in {f.name for f in dataclasses.fields(obj)}:
                raise ValueError(f"unknown config key {key!r}")
            setattr(obj, parts[-2], {**getattr(obj, parts[-2]), parts[-1]: _dict_value(value.strip())})
            continue
        hints = typing.get_type_hints(type(obj))
        name = parts[-1]
        if not dataclasses.is_dataclass(obj) or name not in hints:
            known = ", ".join(f.name for f in dataclasses.fields(obj)) if dataclasses.is_dataclass(obj) else ""
            raise ValueError(f"unknown config key {key!r}; known here: {known}")
        setattr(obj, name, _convert(value.strip(), hints[name], key))
    return cfg


def to_dict(cfg: Any) -> dict[str, Any]:
    return dataclasses.asdict(cfg)


def from_dict(cls: type[C], data: dict[str, Any]) -> C:
    """Rebuild a (nested) dataclass from :func:`to_dict` output; unknown keys are an error."""
    hints = typing.get_type_hints(cls)
    kwargs = {}
    names = {f.name for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    for k, v in data.items():
        if k not in names:
            raise ValueError(f"{cls.__name__}: unknown key {k!r}")
        tp = hints[k]
        if dataclasses.is_dataclass(tp) and isinstance(v, dict):
            v = from_dict(tp, v)
        elif typing.get_origin(tp) is tuple and isinstance(v, list):
            v = tuple(v)
        kwargs[k] = v
    return cls(**kwargs)
