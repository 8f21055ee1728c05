"""Metrics on hand-worked trajectories with exact expected numbers, and ATE against evo's APE."""

from __future__ import annotations

import math

import numpy as np
import pytest

from imot import metrics
from imot.metrics import MetricError, all_metrics, ate, d_rte, pde, t_rte


def _line(n: int, step: float) -> np.ndarray:
    """Straight walk along x, ``step`` metres per sample, starting at the origin."""
    return np.stack([np.arange(n) * step, np.zeros(n)], axis=1)


def test_constant_offset():
    gt = _line(41, 0.25)  # 10 m long
    pred = gt + np.array([3.0, 4.0])
    assert ate(pred, gt) == pytest.approx(5.0, abs=1e-12)
    assert t_rte(pred, gt, rate_hz=100.0) == pytest.approx(0.0, abs=1e-12)
    assert d_rte(pred, gt) == pytest.approx(0.0, abs=1e-12)
    assert pde(pred, gt) == pytest.approx(50.0, abs=1e-10)  # 5 m after 10 m of path


def test_ate_is_euclidean_not_per_component():
    gt = np.zeros((10, 2))
    pred = np.tile([1.0, 1.0], (10, 1))
    # Euclidean RMSE is sqrt(2); RoNIN's per-component RMSE would give 1.0.
    assert ate(pred, gt) == pytest.approx(math.sqrt(2.0))


def test_linear_drift_100hz():
    n = 12001  # two minutes at 100 Hz
    step = 1 / 64  # exact in binary: 1 m of path is exactly 64 samples
    gt = _line(n, step)
    a = np.array([3e-4, 4e-4])  # drift per sample, |a| = 5e-4
    k = np.arange(n)[:, None]
    pred = gt + k * a
    na = 5e-4
    assert ate(pred, gt) == pytest.approx(na * math.sqrt((n - 1) * (2 * n - 1) / 6), rel=1e-12)
    assert t_rte(pred, gt, rate_hz=100.0) == pytest.approx(6000 * na, rel=1e-10)  # 3.0 m per minute
    assert d_rte(pred, gt) == pytest.approx(64 * na, rel=1e-10)
    assert pde(pred, gt) == pytest.approx(64 * na * 100, rel=1e-10)  # 3.2 %


def test_minute_follows_rate():
    n = 24001  # two minutes at 200 Hz
    gt = _line(n, 1 / 128)
    a = np.array([5e-4, 0.0])
    pred = gt + np.arange(n)[:, None] * a
    assert metrics.minute_samples(200.0) == 12000
    assert metrics.minute_samples(100.0) == 6000
    assert t_rte(pred, gt, rate_hz=200.0) == pytest.approx(12000 * 5e-4, rel=1e-10)  # 6 m per minute
    assert t_rte(pred, gt, rate_hz=100.0) == pytest.approx(6000 * 5e-4, rel=1e-10)
    assert t_rte(pred, gt, rate_hz=200.0, minutes=0.5) == pytest.approx(6000 * 5e-4, rel=1e-10)


def test_rotated_copy():
    # The estimate is the ground truth rotated by 60 degrees about the start: frame k is off by
    # 2 sin(30 deg) * k h = k h.
    n, h = 7001, 0.01
    gt = _line(n, h)
    th = math.radians(60)
    rot = np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])
    pred = gt @ rot.T
    k = np.arange(n)
    assert ate(pred, gt) == pytest.approx(h * math.sqrt(np.mean(k.astype(float) ** 2)), rel=1e-10)
    assert t_rte(pred, gt, rate_hz=100.0) == pytest.approx(6000 * h, rel=1e-10)  # every minute window: 60 m off
    assert pde(pred, gt) == pytest.approx(100.0, rel=1e-10)  # final error equals the path length


def test_shorter_than_a_minute_uses_full_length_scaled():
    # 30 s at 100 Hz: one pair (first, last frame), scaled by 1 minute / 30 s.
    n = 3001
    gt = _line(n, 0.01)
    pred = gt.copy()
    pred[-1] += [0.3, 0.4]  # relative error of the single pair: 0.5 m
    assert t_rte(pred, gt, rate_hz=100.0) == pytest.approx(0.5 * 6000 / 3000, rel=1e-12)  # 1.0 m
    # A drift linear in time reads the same per-minute T-RTE whether the sequence is short or long.
    a = np.array([5e-4, 0.0])
    pred_short = gt + np.arange(n)[:, None] * a
    assert t_rte(pred_short, gt, rate_hz=100.0) == pytest.approx(6000 * 5e-4, rel=1e-10)
    # Exactly one minute of samples (N == D) also takes the full-length branch (RoNIN returns NaN there).
    gt6 = _line(6000, 0.01)
    pred6 = gt6 + np.arange(6000)[:, None] * a
    assert t_rte(pred6, gt6, rate_hz=100.0) == pytest.approx(6000 * 5e-4, rel=1e-10)


def test_d_rte_path_with_stops():
    # x: walk 0.5 m steps, stand still for two samples, walk again. Cumulative path s = [0, .5, 1, 1, 1, 1.5, 2].
    # 1 m windows: 0->2, 1->5, 2->6, 3->6, 4->6; frames 5 and 6 never see 1 m more path.
    x = np.array([0.0, 0.5, 1.0, 1.0, 1.0, 1.5, 2.0])
    gt = np.stack([x, np.zeros_like(x)], axis=1)
    pred = gt + np.stack([np.zeros(7), np.arange(7.0)], axis=1)  # error at frame k is (0, k)
    # window errors: 2, 4, 4, 3, 2 -> RMSE sqrt(49 / 5)
    assert d_rte(pred, gt) == pytest.approx(math.sqrt(9.8), rel=1e-12)


def test_d_rte_matches_loop_reference_on_random_walk():
    rng = np.random.default_rng(0)
    n = 600
    steps = rng.normal(size=(n - 1, 2)) * 0.02
    steps[100:180] = 0.0  # a stop
    gt = np.concatenate([[[0.0, 0.0]], np.cumsum(steps, axis=0)])
    pred = gt + np.cumsum(rng.normal(size=(n, 2)) * 0.01, axis=0)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(steps, axis=1))])
    errs = []
    for i in range(n):
        j = i
        while j < n and s[j] - s[i] < 1.0:
            j += 1
        if j < n:
            e = (pred[j] - pred[i]) - (gt[j] - gt[i])
            errs.append(e @ e)
    assert d_rte(pred, gt) == pytest.approx(math.sqrt(np.mean(errs)), rel=1e-12)


def test_bad_input_raises_clear_errors():
    gt = _line(50, 0.01)  # 0.49 m of path
    with pytest.raises(MetricError, match="shorter than the D-RTE distance"):
        d_rte(gt, gt)
    still = np.zeros((50, 2))
    with pytest.raises(MetricError, match="path length is zero"):
        pde(still, still)
    bad = gt.copy()
    bad[7, 1] = np.nan
    with pytest.raises(MetricError, match="first at frame 7"):
        ate(bad, gt)
    with pytest.raises(MetricError, match="same shape"):
        ate(gt[:10], gt)
    with pytest.raises(MetricError, match=r"\(N, 2\)"):
        ate(np.zeros((10, 3)), np.zeros((10, 3)))
    with pytest.raises(MetricError, match="at least 2"):
        t_rte(gt[:1], gt[:1], 100.0)
    with pytest.raises(MetricError, match="rate"):
        t_rte(gt, gt, 0.0)


def test_all_metrics_nan_with_reason():
    still = np.zeros((500, 2))
    pred = still + 0.1
    m = all_metrics(pred, still, rate_hz=100.0)
    assert set(m) == {"ate", "t_rte", "d_rte", "pde"}
    assert m["ate"] == pytest.approx(math.sqrt(0.02))
    assert m["t_rte"] == pytest.approx(0.0)
    assert math.isnan(m["d_rte"]) and math.isnan(m["pde"])
    assert set(m.reasons) == {"d_rte", "pde"}
    assert "zero" in m.reasons["pde"]
    with pytest.raises(MetricError):
        all_metrics(pred, still, rate_hz=100.0, strict=True)
    good = all_metrics(_line(200, 0.01) + 1.0, _line(200, 0.01), 100.0)
    assert good.reasons == {} and all(np.isfinite(v) for v in good.values())


def test_ate_matches_evo_ape_on_random_walks():
    evo_metrics = pytest.importorskip("evo.core.metrics")
    evo_traj = pytest.importorskip("evo.core.trajectory")
    rng = np.random.default_rng(42)
    for _ in range(3):
        n = int(rng.integers(200, 2000))
        gt = np.cumsum(rng.normal(size=(n, 2)) * 0.05, axis=0)
        pred = gt + np.cumsum(rng.normal(size=(n, 2)) * 0.02, axis=0)
        ts = np.arange(n) / 100.0
        quat = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))

        def traj(p):
            return evo_traj.PoseTrajectory3D(np.column_stack([p, np.zeros(n)]), quat, ts)  # noqa: B023

        ape = evo_metrics.APE(evo_metrics.PoseRelation.translation_part)
        ape.process_data((traj(gt), traj(pred)))
        ref = ape.get_statistic(evo_metrics.StatisticsType.rmse)
        assert ate(pred, gt) == pytest.approx(ref, rel=1e-9)


def test_standing_still_ate_is_the_rms_distance_from_the_start():
    from imot.metrics import standing_still_ate

    gt = np.array([[1.0, 1.0], [4.0, 5.0], [1.0, 1.0], [1.0, 13.0]])  # distances 0, 5, 0, 12
    assert standing_still_ate(gt) == pytest.approx(np.sqrt((25 + 144) / 4))
