"""Tiny recordings written in each dataset's exact on-disk layout, from one known motion.

The motion: a phone tilted by a fixed angle, turning about the vertical at a constant rate, moving along
pos(t) = (sin t, 0.5 t, 0) m. Its true device-to-global orientation, gyro, specific force and positions are
known in closed form, so a reader's output can be compared with the truth.
"""

from __future__ import annotations

import json
from pathlib import Path

import h5py
import numpy as np
import pandas as pd

from imot import rotations
from imot.data.sequence import GRAVITY


def motion(n: int = 600, rate: float = 200.0, yaw_rate: float = 0.3, tilt_deg: float = 20.0) -> dict:
    t = np.arange(n) / rate
    tilt = rotations.from_axis_angle(np.array([1.0, 0.5, 0.0]), np.full(n, np.radians(tilt_deg)))
    ori = rotations.multiply(rotations.yaw_quaternion(yaw_rate * t), tilt)
    pos = np.stack([np.sin(t), 0.5 * t, np.zeros(n)], axis=1)
    a_world = np.stack([-np.sin(t), np.zeros(n), np.zeros(n)], axis=1)
    sf_world = a_world + np.array([0.0, 0.0, GRAVITY])
    inv = rotations.conjugate(ori)
    acc = rotations.rotate(inv, sf_world)
    gyro = rotations.rotate(inv, np.tile([0.0, 0.0, yaw_rate], (n, 1)))
    return {"t": t, "rate": rate, "ori": ori, "pos": pos, "acc": acc, "gyro": gyro, "a_world": a_world}


def write_ronin(folder: Path, m: dict, annotated: bool = True, grav_key: str = "gravity", drop: str | None = None,
                info_extra: dict | None = None) -> Path:
    """RoNIN folder: data.hdf5 (synced/*, pose/*) + info.json, with bias, scale, calibration and a heading offset."""
    folder.mkdir(parents=True, exist_ok=True)
    n = m["t"].shape[0]
    gyro_bias = np.array([0.01, -0.02, 0.03])
    acce_bias = np.array([0.1, -0.05, 0.2])
    acce_scale = np.array([1.01, 0.99, 1.02])
    start_cal = rotations.from_axis_angle(np.array([0.0, 0.0, 1.0]), np.array(0.7))
    game_rv = rotations.multiply(rotations.yaw_quaternion(np.full(n, 1.2)), m["ori"])  # arbitrary heading
    tango_ori = rotations.multiply(m["ori"], rotations.conjugate(start_cal))
    data = {
        "synced/time": 1000.0 + m["t"],
        "synced/gyro_uncalib": m["gyro"] + gyro_bias,
        "synced/gyro": m["gyro"],
        "synced/acce": m["acc"] / acce_scale + acce_bias,
        "synced/linacce": m["acc"] * 0,
        f"synced/{grav_key}": rotations.rotate(rotations.conjugate(m["ori"]), np.tile([0, 0, GRAVITY], (n, 1))),
        "synced/game_rv": game_rv,
        "synced/rv": game_rv,
        "synced/magnet": np.zeros((n, 3)),
        "raw/imu/step": np.zeros((1, 2)),
    }
    if annotated:
        data["pose/tango_pos"] = m["pos"] + np.array([5.0, -3.0, 1.0])
        data["pose/tango_ori"] = tango_ori
    if drop:
        data.pop(drop)
    with h5py.File(folder / "data.hdf5", "w") as f:
        for k, v in data.items():
            f.create_dataset(k, data=v)
    info = {
        "imu_init_gyro_bias": gyro_bias.tolist(),
        "imu_acce_bias": acce_bias.tolist(),
        "imu_acce_scale": acce_scale.tolist(),
        "start_calibration": start_cal.tolist(),
        "start_frame": 0,
        "device": "fixture",
        "grv_ori_error": 3.0,
    }
    if not annotated:
        info = {"type": "unannotated", "imu_init_gyro_bias": gyro_bias.tolist(), "device": "fixture"}
    info.update(info_extra or {})
    (folder / "info.json").write_text(json.dumps(info))
    return folder


def write_oxiod(root: Path, m: dict, name: str = "handheld/data1/2", r_cal: np.ndarray | None = None,
                yaw_off: float = 0.8, time_col: np.ndarray | None = None, yaw_drift: float = 0.0,
                field: np.ndarray | None = None) -> Path:
    """OxIOD ``<mode>/<session>/syn/imuK.csv`` + ``viK.csv``: headerless, constant time column, Vicon x,y,z,w.

    ``yaw_drift`` [rad/s] makes the attitude's heading drift from the truth (as CoreMotion's does); ``field`` is
    a constant global magnetic field [uT] written, in the device frame, into the magnetometer columns.
    """
    from imot.data.readers.oxiod import R_CAL_WXYZ

    r_cal = R_CAL_WXYZ if r_cal is None else r_cal
    prefix, k = name.rsplit("/", 1)
    syn = root / prefix / "syn"
    syn.mkdir(parents=True, exist_ok=True)
    n = m["t"].shape[0]
    # R_vicon = R_off R_att R_cal and the device's true orientation is R_vicon R_cal^-1 = R_off R_att.
    r_att = rotations.multiply(rotations.yaw_quaternion(-yaw_off - yaw_drift * m["t"]), m["ori"])
    mag = np.zeros((n, 3)) if field is None else rotations.rotate(rotations.conjugate(m["ori"]), np.tile(field, (n, 1)))
    yaw, pitch, roll = rotations.to_scipy(r_att).as_euler("ZXY").T
    grav = rotations.rotate(rotations.conjugate(r_att), np.tile([0.0, 0.0, -1.0], (n, 1)))
    user = -m["acc"] / GRAVITY - grav
    time = np.full(n, 1.4955e11) if time_col is None else time_col
    imu = np.column_stack([time, roll, pitch, yaw, m["gyro"], grav, user, mag])
    q_vic = rotations.multiply(m["ori"], r_cal)
    vi = np.column_stack([time, 55308 + np.arange(n), m["pos"], q_vic[:, [1, 2, 3, 0]]])
    np.savetxt(syn / f"imu{k}.csv", imu, delimiter=",", fmt="%.9g")
    np.savetxt(syn / f"vi{k}.csv", vi, delimiter=",", fmt="%.9g")
    return syn / f"imu{k}.csv"


def csv_frame(m: dict, with_pos: bool = True) -> pd.DataFrame:
    cols = {"t": m["t"]}
    for i, a in enumerate("xyz"):
        cols[f"gyro_{a}"] = m["gyro"][:, i]
    for i, a in enumerate("xyz"):
        cols[f"acc_{a}"] = m["acc"][:, i]
    for i, a in enumerate("wxyz"):
        cols[f"q_{a}"] = m["ori"][:, i]
    if with_pos:
        for i, a in enumerate("xyz"):
            cols[f"pos_{a}"] = m["pos"][:, i]
    return pd.DataFrame(cols)


def write_csv(path: Path, m: dict, with_pos: bool = True) -> Path:
    csv_frame(m, with_pos).to_csv(path, index=False)
    return path


def write_ridi(folder: Path, m: dict) -> Path:
    (folder / "processed").mkdir(parents=True, exist_ok=True)
    n = m["t"].shape[0]
    rv = rotations.multiply(rotations.yaw_quaternion(np.full(n, -0.5)), m["ori"])
    cols = {"time": (m["t"] * 1e9 + 1.5e18).astype(np.int64)}
    for name, arr in (("gyro", m["gyro"]), ("acce", m["acc"]), ("linacce", m["acc"] * 0), ("grav", m["acc"] * 0),
                      ("magnet", m["acc"] * 0), ("pos", m["pos"])):
        for i, a in enumerate("xyz"):
            cols[f"{name}_{a}"] = arr[:, i]
    for name, arr in (("ori", m["ori"]), ("rv", rv)):
        for i, a in enumerate("wxyz"):
            cols[f"{name}_{a}"] = arr[:, i]
    pd.DataFrame(cols).to_csv(folder / "processed" / "data.csv", index=False)
    return folder


def write_idol(path: Path, m: dict, tilt_frame_deg: float = 10.0) -> Path:
    """IDOL feather whose ground-truth frame is tilted (not gravity-aligned), iPhone acc in g with iOS sign."""
    path.parent.mkdir(parents=True, exist_ok=True)
    n = m["t"].shape[0]
    frame = rotations.from_axis_angle(np.array([0.0, 1.0, 0.0]), np.array(np.radians(tilt_frame_deg)))
    q = rotations.multiply(np.broadcast_to(frame, (n, 4)), m["ori"])
    pos = rotations.rotate(frame, m["pos"])
    df = pd.DataFrame({"timestamp": m["t"] + 50.0})
    for i, a in enumerate("WXYZ"):
        df[f"orient{a}"] = q[:, i]
    for i, a in enumerate("XYZ"):
        df[f"processedPos{a}"] = pos[:, i]
        df[f"iphoneAcc{a}"] = -m["acc"][:, i] / GRAVITY
        df[f"iphoneGyro{a}"] = m["gyro"][:, i]
        df[f"iphoneMag{a}"] = 0.0
    df.to_feather(path)
    return path


def write_tlio(folder: Path, m: dict) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    n = m["t"].shape[0]
    g_w = rotations.rotate(m["ori"], m["gyro"])
    a_w = rotations.rotate(m["ori"], m["acc"])
    vel = np.gradient(m["pos"], m["t"], axis=0)
    arr = np.column_stack([(m["t"] * 1e6 + 1e9), g_w, a_w, m["ori"][:, [1, 2, 3, 0]], m["pos"], vel])
    assert arr.shape == (n, 17)
    np.save(folder / "imu0_resampled.npy", arr)
    desc = {"columns_name(width)": ["ts_us(1)", "gyr_compensated_rotated_in_World(3)",
                                    "acc_compensated_rotated_in_World(3)", "qxyzw_World_Device(4)",
                                    "pos_World_Device(3)", "vel_World(3)"], "num_rows": n}
    (folder / "imu0_resampled_description.json").write_text(json.dumps(desc))
    return folder


__all__ = ["csv_frame", "motion", "write_csv", "write_idol", "write_oxiod", "write_ridi", "write_ronin",
           "write_tlio"]
