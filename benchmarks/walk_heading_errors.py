"""Per walk of an evaluation folder: the median heading error of the predicted velocity, its speed ratio, its bias.

    python benchmarks/walk_heading_errors.py EVAL_DIR [EVAL_DIR ...]

Over the walking windows only (true speed above 0.3 m/s): the median of |angle(v_pred) - angle(v_true)| in
degrees (about 180 for a walk walked backwards) and mean |v_pred| / mean |v_true|; over the whole walk the
length of the mean error vector, mean(v_pred - v_true) [m/s] (on a walk through every heading the true velocity
averages out, so this is a constant bias of the output; 0.04 m/s drifts 5 m in two minutes). Reads the
evaluation folder's ``predictions/*.npz`` (``imot evaluate``'s output); it tells a direction error from a speed
error and from a bias, which the ATE alone does not.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np


def walk_errors(npz: Path, min_speed: float = 0.3) -> tuple[float, float, float]:
    """(median heading error [deg], speed ratio, |mean velocity error| [m/s]) of one prediction file."""
    z = np.load(npz)
    pred, true = z["vel_pred"], z["vel_gt"]
    bias = float(np.linalg.norm((pred - true).mean(axis=0)))
    walking = np.linalg.norm(true, axis=1) > min_speed
    if not walking.any():
        return float("nan"), float("nan"), bias
    p, t = pred[walking], true[walking]
    turn = np.angle(np.exp(1j * (np.arctan2(p[:, 1], p[:, 0]) - np.arctan2(t[:, 1], t[:, 0]))))
    ratio = np.linalg.norm(p, axis=1).mean() / np.linalg.norm(t, axis=1).mean()
    return float(np.degrees(np.median(np.abs(turn)))), float(ratio), bias


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("folders", nargs="+", type=Path, help="evaluation folders (with predictions/*.npz)")
    args = ap.parse_args()
    for folder in args.folders:
        files = sorted((folder / "predictions").glob("*.npz"))
        if not files:
            raise SystemExit(f"walk_heading_errors.py: {folder}: no predictions/*.npz (an imot evaluate folder?)")
        cells = [f"{f.stem} {h:.0f} deg x{r:.2f} bias {b:.3f} m/s" for f in files for h, r, b in [walk_errors(f)]]
        print(f"{folder}: " + "; ".join(cells))


if __name__ == "__main__":
    main()
