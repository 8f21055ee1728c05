"""Heading corrections of a phone's own orientation (imot.data.heading) and the OxIOD reader's ``heading`` option."""

from __future__ import annotations

import warnings

import fixtures as fx
import numpy as np
import pytest

from imot import rotations
from imot.data.errors import DataError, DataWarning
from imot.data.heading import HeadingTracker, MagneticHeading, correct_heading, gyro_heading, magnetic_heading
from imot.data.registry import read_sequence

FIELD = np.array([15.0, 0.0, -45.0])  # uT: a horizontal part and a larger downward part, as in Oxford


def heading_error_deg(ori: np.ndarray, truth: np.ndarray) -> np.ndarray:
    err = np.degrees(np.unwrap(rotations.swing_yaw(rotations.multiply(truth, rotations.conjugate(ori)))))
    return np.abs(err)


def up_in_device(ori: np.ndarray) -> np.ndarray:
    return rotations.rotate(rotations.conjugate(ori), np.tile([0.0, 0.0, 1.0], (ori.shape[0], 1)))


def drifting(m: dict, rate: float) -> np.ndarray:
    """The true orientation with a heading that drifts at ``rate`` [rad/s] (the tilt untouched)."""
    return rotations.multiply(rotations.yaw_quaternion(rate * m["t"]), m["ori"])


def device_field(m: dict, n: int) -> np.ndarray:
    return rotations.rotate(rotations.conjugate(m["ori"]), np.tile(FIELD, (n, 1)))


def test_gyro_heading_undoes_a_drifting_attitude_heading_and_keeps_the_tilt():
    m = fx.motion(n=3000, rate=100.0, yaw_rate=0.4, tilt_deg=35.0)
    att = drifting(m, 0.02)  # 34 degrees off after 30 s
    fixed = gyro_heading(att, m["gyro"], m["rate"])
    assert heading_error_deg(att, m["ori"])[-1] > 30
    assert heading_error_deg(fixed, m["ori"]).max() < 0.05
    np.testing.assert_allclose(up_in_device(fixed), up_in_device(att), atol=1e-9)


def test_magnetic_heading_follows_a_gyro_bias_drift_without_lag():
    """A constant gyro bias makes the gyro heading drift linearly; the type-2 filter tracks a ramp with no lag."""
    m = fx.motion(n=30000, rate=100.0, yaw_rate=0.2, tilt_deg=25.0)  # 300 s
    biased = drifting(m, np.radians(0.5))  # 150 degrees off at the end
    mag = device_field(m, m["t"].size)
    fixed = magnetic_heading(biased, mag, m["rate"], MagneticHeading(tau_s=10.0))
    err = heading_error_deg(fixed, m["ori"])
    assert heading_error_deg(biased, m["ori"])[-1] > 140
    assert err[-10000:].max() < 0.5  # after 200 s: no steady lag (a first-order filter would lag 5 degrees)
    np.testing.assert_allclose(up_in_device(fixed), up_in_device(biased), atol=1e-9)


def test_magnetic_disturbance_is_gated_out():
    m = fx.motion(n=12000, rate=100.0, yaw_rate=0.2, tilt_deg=10.0)
    mag = device_field(m, m["t"].size)
    disturbed = mag.copy()
    # 20 s near steel: the field's direction swings by 60 degrees and its strength grows by a half
    burst = slice(4000, 6000)
    extra = rotations.rotate(rotations.conjugate(m["ori"][burst]), np.tile([0.0, 30.0, -20.0], (2000, 1)))
    disturbed[burst] += extra
    cfg = MagneticHeading(tau_s=10.0)
    gated = heading_error_deg(magnetic_heading(m["ori"], disturbed, m["rate"], cfg), m["ori"])
    ungated = heading_error_deg(magnetic_heading(m["ori"], disturbed, m["rate"],
                                                 MagneticHeading(tau_s=10.0, norm_gate=1e9, dip_gate_deg=1e9)),
                                m["ori"])
    assert ungated.max() > 20
    assert gated.max() < 0.5


def test_correct_heading_choices_and_errors():
    m = fx.motion(n=500, rate=100.0)
    att = drifting(m, 0.05)
    assert correct_heading(att, m["gyro"], 100.0, "attitude") is att
    np.testing.assert_allclose(correct_heading(att, m["gyro"], 100.0, "gyro"), gyro_heading(att, m["gyro"], 100.0))
    with pytest.raises(ValueError, match="magnetometer samples"):
        correct_heading(att, m["gyro"], 100.0, "magnetometer")
    with pytest.raises(ValueError, match="attitude, gyro, magnetometer"):
        correct_heading(att, m["gyro"], 100.0, "compass")
    with pytest.raises(ValueError, match="tau_s"):
        MagneticHeading(tau_s=0.0)


def _chunked(tracker: HeadingTracker, m: dict, ori: np.ndarray, mag: np.ndarray | None, sizes) -> np.ndarray:
    out, i, k = [], 0, 0
    while i < ori.shape[0]:
        j = min(ori.shape[0], i + sizes[k % len(sizes)])
        out.append(tracker.push(m["t"][i:j], m["gyro"][i:j], ori[i:j], None if mag is None else mag[i:j]))
        i, k = j, k + 1
    out.append(tracker.finish())
    return np.concatenate(out)


@pytest.mark.parametrize("heading", ["gyro", "magnetometer"])
def test_heading_tracker_in_chunks_equals_the_batch_correction(heading):
    """The streaming correction (any chunk sizes, state carried over) gives the batch result, through a
    magnetic disturbance that is gated and a heading that wraps past +-180 degrees several times."""
    m = fx.motion(n=6000, rate=100.0, yaw_rate=0.6, tilt_deg=20.0)  # 60 s, 2000 degrees of turning
    att = drifting(m, 0.03)
    mag = device_field(m, m["t"].size)
    burst = slice(2500, 3200)
    mag[burst] += rotations.rotate(rotations.conjugate(m["ori"][burst]), np.tile([0.0, 30.0, -20.0], (700, 1)))
    cfg = MagneticHeading(tau_s=10.0)
    batch = correct_heading(att, m["gyro"], m["rate"], heading, mag, cfg, t=m["t"])
    for sizes in ([1, 7, 250, 3], [6000], [199, 1, 1, 2]):
        got = _chunked(HeadingTracker(heading, cfg), m, att, mag, sizes)
        assert got.shape == batch.shape
        np.testing.assert_allclose(got, batch, atol=1e-9, rtol=0)
    # a stream shorter than the magnetometer's 2 s reference is released by finish(), as the batch call gives it
    short = slice(0, 150)
    short_batch = correct_heading(att[short], m["gyro"][short], m["rate"], heading, mag[short], cfg, t=m["t"][short])
    tracker = HeadingTracker(heading, cfg)
    first = tracker.push(m["t"][short], m["gyro"][short], att[short], mag[short])
    assert first.shape[0] == (150 if heading == "gyro" else 0)
    np.testing.assert_allclose(np.concatenate([first, tracker.finish()]), short_batch, atol=1e-9, rtol=0)


def test_heading_tracker_errors():
    m = fx.motion(n=300, rate=100.0)
    with pytest.raises(ValueError, match="magnetometer samples"):
        HeadingTracker("magnetometer").push(m["t"], m["gyro"], m["ori"])
    with pytest.raises(ValueError, match="attitude, gyro, magnetometer"):
        HeadingTracker("compass")
    np.testing.assert_array_equal(HeadingTracker("attitude").push(m["t"], m["gyro"], m["ori"]), m["ori"])


def read(imu, **options):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DataWarning)
        return read_sequence(imu, **options)


def test_oxiod_reader_heading_option(tmp_path):
    m = fx.motion(n=3000, rate=100.0, yaw_rate=0.3)
    imu = fx.write_oxiod(tmp_path, m, yaw_off=1.0, yaw_drift=0.01, field=FIELD)
    plain = read(imu, orientation="device")
    assert plain.metadata["heading"] == "attitude"
    assert heading_error_deg(plain.ori, plain.ori_gt)[-1] > 15
    for heading in ("gyro", "magnetometer"):
        seq = read(imu, orientation="device", heading=heading)
        assert seq.metadata["heading"] == heading
        assert heading_error_deg(seq.ori, seq.ori_gt).max() < 1.0, heading


def test_oxiod_reader_heading_errors_name_the_file(tmp_path):
    m = fx.motion(n=400, rate=100.0)
    imu = fx.write_oxiod(tmp_path, m)  # magnetometer columns all zero
    with pytest.raises(DataError, match=r"imu2\.csv.*orientation=device"):
        read(imu, heading="gyro")
    with pytest.raises(DataError, match=r"imu2\.csv.*heading must be one of"):
        read(imu, orientation="device", heading="compass")
    with pytest.raises(DataError, match=r"imu2\.csv.*magnetometer columns 14-16 read \(near\) zero"):
        read(imu, orientation="device", heading="magnetometer")


def write_csv_with_field(path, m: dict, att: np.ndarray, mag: np.ndarray | None):
    frame = fx.csv_frame(m, with_pos=False)
    for i, a in enumerate("wxyz"):
        frame[f"q_{a}"] = att[:, i]
    if mag is not None:
        for i, a in enumerate("xyz"):
            frame[f"mag_{a}"] = mag[:, i]
    frame.to_csv(path, index=False)
    return path


def test_csv_reader_heading_option(tmp_path):
    m = fx.motion(n=3000, rate=100.0, yaw_rate=0.3)
    att = drifting(m, 0.01)
    path = write_csv_with_field(tmp_path / "walk.csv", m, att, device_field(m, m["t"].size))
    plain = read(path)
    assert plain.metadata["heading"] == "file"
    assert heading_error_deg(plain.ori, m["ori"])[-1] > 15
    for heading in ("gyro", "magnetometer"):
        seq = read(path, heading=heading)
        assert seq.metadata["heading"] == heading
        assert heading_error_deg(seq.ori, m["ori"]).max() < 1.0, heading


def test_csv_reader_heading_errors_name_the_file(tmp_path):
    m = fx.motion(n=400, rate=100.0)
    no_mag = write_csv_with_field(tmp_path / "a.csv", m, m["ori"], None)
    with pytest.raises(DataError, match=r"a\.csv.*missing column\(s\) mag_x, mag_y, mag_z"):
        read(no_mag, heading="magnetometer")
    with pytest.raises(DataError, match=r"a\.csv.*heading must be one of file, gyro, magnetometer"):
        read(no_mag, heading="compass")
    mag = device_field(m, 400)
    mag[50] = np.nan
    holed = write_csv_with_field(tmp_path / "b.csv", m, m["ori"], mag)
    with pytest.raises(DataError, match=r"b\.csv.*mag_x\.\.mag_z: 1 rows with NaN/inf, first at row 50"):
        read(holed, heading="magnetometer")
    assert read(holed).metadata["heading"] == "file"  # the magnetometer is not read without the option
