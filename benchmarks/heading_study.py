"""Heading study: how far each heading source of the phone's own orientation drifts from the Vicon heading.

For every OxIOD walk of the lists, the RMS over the walk of the heading error (the twist about the vertical of
R_vicon R_dev^-1, start-aligned) for CoreMotion's attitude, the gyro heading and the magnetometer heading of
:mod:`imot.data.heading` over a grid of filter settings. Settings are picked on the training and validation
walks (the ``train + val`` column); the test walks are printed beside, for the record. Prints a markdown table.

    python benchmarks/heading_study.py --root ../shared/data/oxiod
"""

from __future__ import annotations

import argparse
import warnings
from pathlib import Path

import numpy as np

LISTS = Path(__file__).resolve().parents[1] / "lists" / "oxiod"
GRID = [(tau, gate) for tau in (10.0, 30.0, 100.0) for gate in ((1e9, 1e9), (0.10, 10.0), (0.05, 5.0))]


def names(kind: str) -> list[str]:
    lines = (LISTS / f"{kind}.txt").read_text().splitlines()
    return [ln.strip() for ln in lines if ln.strip() and not ln.startswith("#")]


def rms_heading_error(ori: np.ndarray, truth: np.ndarray) -> float:
    from imot import rotations

    err = np.degrees(np.unwrap(rotations.swing_yaw(rotations.multiply(truth, rotations.conjugate(ori)))))
    return float(np.sqrt(np.mean((err - err[0]) ** 2)))


def main() -> None:
    from imot.data.heading import MagneticHeading, gyro_heading, magnetic_heading
    from imot.data.readers.oxiod import read_oxiod

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--root", default="../shared/data/oxiod")
    args = ap.parse_args()
    select = names("train") + names("val")
    test = names("test_unseen")
    walks = select + test
    rows: dict[str, list[float]] = {}
    for name in walks:
        mode, session, k = name.split("/")
        path = Path(args.root) / mode / session / "syn" / f"imu{k}.csv"
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            seq = read_oxiod(path, orientation="device")
        mag = np.loadtxt(path, delimiter=",", usecols=(13, 14, 15))
        gyro_ori = gyro_heading(seq.ori, seq.gyro, seq.rate_hz)
        rows.setdefault("attitude", []).append(rms_heading_error(seq.ori, seq.ori_gt))
        rows.setdefault("gyro", []).append(rms_heading_error(gyro_ori, seq.ori_gt))
        for tau, (norm_gate, dip_gate) in GRID:
            cfg = MagneticHeading(tau_s=tau, norm_gate=norm_gate, dip_gate_deg=dip_gate)
            gate = "no gate" if norm_gate > 1 else f"gate {norm_gate:g} / {dip_gate:g} deg"
            label = f"magnetometer tau {tau:g} s, {gate}"
            rows.setdefault(label, []).append(rms_heading_error(magnetic_heading(gyro_ori, mag, seq.rate_hz, cfg),
                                                                seq.ori_gt))
    n = len(select)
    header = ["heading source", *walks, "train + val", "test"]
    print("| " + " | ".join(header) + " |")
    print("|" + "---|" * len(header))
    for label, vals in rows.items():
        cells = [f"{v:.1f}" for v in vals] + [f"{np.mean(vals[:n]):.1f}", f"{np.mean(vals[n:]):.1f}"]
        print(f"| {label} | " + " | ".join(cells) + " |")
    print(f"\nRMS heading error [deg] against Vicon, start-aligned; 'train + val' is the mean over {n} walks.")


if __name__ == "__main__":
    main()
