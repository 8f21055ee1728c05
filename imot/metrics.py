"""Trajectory metrics of the iMoT paper (appendix; Eq. M1-M4 of docs/design.md#metrics). NumPy only.

Knows no data or model.

All four compare an estimated 2-D trajectory ``pred`` with the ground truth ``gt``, both (N, 2) positions [m] in
the same global frame, one row per frame, no alignment (the estimate starts from the ground-truth start).

- ATE   = sqrt(mean_t ||pred_t - gt_t||^2): the Euclidean RMSE. RoNIN's code takes the RMSE over the x and y
  components, which is this divided by sqrt(2); the paper defines the Euclidean one, so that is what we report.
- T-RTE = sqrt(mean_t ||(pred_{t+D} - pred_t) - (gt_{t+D} - gt_t)||^2) over every t with t + D < N, where
  D = round(minutes * 60 * rate_hz) samples: the minute follows the sequence's own rate (IMUNet's fixed 12000
  samples is a minute only at 200 Hz). A sequence of N <= D samples has no full minute: it uses its whole length,
  D' = N - 1 (one pair, first and last frame), and the error is scaled by D / D' = (1 minute) / (its duration).
  RoNIN scales by D / N instead (samples rather than intervals); the two differ by the factor N / (N - 1), under
  0.1 % for any sequence over 1000 samples. We divide by the span actually measured, so that a drift growing
  linearly in time gives the same T-RTE whether the sequence is shorter or longer than a minute.
  RoNIN's code also returns NaN for N == D exactly (an empty window); here N == D takes the short-sequence branch.
- D-RTE = the same RMSE where the offset for frame t is the number of samples the ground truth needs to travel
  ``distance_m`` (1 m) along its path from t: the first j with s_j - s_t >= distance_m, s the cumulative 2-D path
  length (found for all t at once with ``np.searchsorted``). Frames from which the ground truth never travels
  that far again are left out; stops (flat s) simply stretch the window. A ground-truth path shorter than
  ``distance_m`` in total has no window at all -> error.
- PDE   = ||pred_{N-1} - gt_{N-1}|| / (ground-truth 2-D path length) * 100, in percent (TLIO's ``drift_pos``).

Bad input policy (decided here, relied on by the evaluation output): each metric function raises
:class:`MetricError` (a ``ValueError``) with the reason: wrong shapes, fewer than 2 frames, NaN/inf positions,
zero ground-truth path length (PDE), a path shorter than the D-RTE distance. It never returns a number it could
not compute. :func:`all_metrics` is the forgiving wrapper for evaluation loops: a metric that cannot be computed
is NaN and its reason is kept in the returned mapping's ``reasons`` attribute (``strict=True`` re-raises).
"""

from __future__ import annotations

import numpy as np

METRIC_NAMES = ("ate", "t_rte", "d_rte", "pde")
METRIC_UNITS = {"ate": "m", "t_rte": "m", "d_rte": "m", "pde": "%"}


class MetricError(ValueError):
    """A metric cannot be computed for these trajectories; the message says why."""


class Metrics(dict):
    """``dict[str, float]`` of the four metrics, with ``reasons: dict[str, str]`` for any that are NaN."""

    def __init__(self, values: dict[str, float], reasons: dict[str, str]):
        super().__init__(values)
        self.reasons = reasons


def _check(pred: np.ndarray, gt: np.ndarray, min_frames: int = 2) -> tuple[np.ndarray, np.ndarray]:
    pred = np.asarray(pred, dtype=np.float64)
    gt = np.asarray(gt, dtype=np.float64)
    for name, a in (("pred", pred), ("gt", gt)):
        if a.ndim != 2 or a.shape[1] != 2:
            raise MetricError(f"{name} must be (N, 2) planar positions, got shape {a.shape} (pass pos[:, :2])")
    if pred.shape != gt.shape:
        raise MetricError(f"pred and gt must have the same shape, got {pred.shape} and {gt.shape}")
    if pred.shape[0] < min_frames:
        raise MetricError(f"trajectory has {pred.shape[0]} frames, at least {min_frames} needed")
    for name, a in (("pred", pred), ("gt", gt)):
        bad = ~np.isfinite(a).all(axis=1)
        if bad.any():
            idx = np.flatnonzero(bad)
            raise MetricError(f"{name} has {idx.size} non-finite (NaN/inf) positions, first at frame {idx[0]}")
    return pred, gt


def path_length(gt: np.ndarray) -> float:
    """2-D length of a path [m]: the sum of its step lengths."""
    gt = np.asarray(gt, dtype=np.float64)
    return float(np.linalg.norm(np.diff(gt[:, :2], axis=0), axis=1).sum())


def _rmse_of_offsets(pred: np.ndarray, gt: np.ndarray, start: np.ndarray, end: np.ndarray) -> float:
    err = (pred[end] - pred[start]) - (gt[end] - gt[start])
    return float(np.sqrt(np.mean(np.sum(err * err, axis=1))))


def ate(pred: np.ndarray, gt: np.ndarray) -> float:
    """Absolute trajectory error [m]: Euclidean RMSE of the position error over all frames."""
    pred, gt = _check(pred, gt, min_frames=1)
    d = pred - gt
    return float(np.sqrt(np.mean(np.sum(d * d, axis=1))))


def standing_still_ate(gt: np.ndarray) -> float:
    """ATE [m] of an estimate that never leaves the start position: the level any method must beat."""
    gt = np.asarray(gt, dtype=np.float64)
    return ate(np.repeat(gt[:1], gt.shape[0], axis=0), gt)


def minute_samples(rate_hz: float, minutes: float = 1.0) -> int:
    """Samples in ``minutes`` at ``rate_hz`` (6000 at 100 Hz, 12000 at 200 Hz)."""
    if not np.isfinite(rate_hz) or rate_hz <= 0:
        raise MetricError(f"sample rate must be positive, got {rate_hz}")
    if not np.isfinite(minutes) or minutes <= 0:
        raise MetricError(f"T-RTE interval must be positive, got {minutes} minutes")
    return max(1, int(round(minutes * 60.0 * rate_hz)))


def t_rte(pred: np.ndarray, gt: np.ndarray, rate_hz: float, minutes: float = 1.0) -> float:
    """Time-relative trajectory error [m] over ``minutes`` at the sequence's own rate (see module docstring).

    Sequences of at most one minute use their full length with the error scaled by (1 minute / duration).
    """
    pred, gt = _check(pred, gt)
    n = pred.shape[0]
    d = minute_samples(rate_hz, minutes)
    if n > d:
        start = np.arange(n - d)
        return _rmse_of_offsets(pred, gt, start, start + d)
    span = n - 1
    return _rmse_of_offsets(pred, gt, np.array([0]), np.array([span])) * (d / span)


def d_rte(pred: np.ndarray, gt: np.ndarray, distance_m: float = 1.0) -> float:
    """Distance-relative trajectory error [m]: windows end where the ground truth has travelled ``distance_m``."""
    pred, gt = _check(pred, gt)
    if not np.isfinite(distance_m) or distance_m <= 0:
        raise MetricError(f"D-RTE distance must be positive, got {distance_m}")
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(gt, axis=0), axis=1))])
    if s[-1] < distance_m:
        raise MetricError(f"ground-truth path is {s[-1]:.3f} m long, shorter than the D-RTE distance of "
                          f"{distance_m} m")
    end = np.searchsorted(s, s + distance_m, side="left")
    start = np.flatnonzero(end < s.shape[0])
    return _rmse_of_offsets(pred, gt, start, end[start])


def pde(pred: np.ndarray, gt: np.ndarray) -> float:
    """Position drift error [%]: final position error over the ground-truth path length, times 100."""
    pred, gt = _check(pred, gt)
    length = path_length(gt)
    if length <= 0:
        raise MetricError("ground-truth path length is zero, so the position drift error is undefined")
    return float(np.linalg.norm(pred[-1] - gt[-1]) / length * 100.0)


def all_metrics(pred: np.ndarray, gt: np.ndarray, rate_hz: float, minutes: float = 1.0, distance_m: float = 1.0,
                strict: bool = False) -> Metrics:
    """The four metrics as ``{"ate", "t_rte", "d_rte", "pde"}``.

    A metric that cannot be computed is NaN and ``result.reasons[name]`` says why (``strict=True`` raises the
    :class:`MetricError` instead), so one bad sequence does not stop an evaluation but never yields a silent
    number.
    """
    funcs = {
        "ate": lambda: ate(pred, gt),
        "t_rte": lambda: t_rte(pred, gt, rate_hz, minutes),
        "d_rte": lambda: d_rte(pred, gt, distance_m),
        "pde": lambda: pde(pred, gt),
    }
    values: dict[str, float] = {}
    reasons: dict[str, str] = {}
    for name, fn in funcs.items():
        try:
            values[name] = fn()
        except MetricError as exc:
            if strict:
                raise
            values[name] = float("nan")
            reasons[name] = str(exc)
    return Metrics(values, reasons)
