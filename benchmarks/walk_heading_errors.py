"""Per walk of an evaluation folder: the median heading error of the predicted velocity and its speed ratio.

    python benchmarks/walk_heading_errors.py EVAL_DIR [EVAL_DIR ...]

Over the walking windows only (true speed above 0.3 m/s): the median of |angle(v_pred) - angle(v_true)| in
degrees (about 180 for a walk walked backwards) and mean |v_pred| / mean |v_true|. Reads the evaluation
folder's ``predictions/*.npz`` (``imot evaluate``'s output); it tells a direction error from a speed error,
which the ATE alone does not.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np


def walk_errors(npz: Path, min_speed: float = 0.3) -> tuple[float, float]:
    """(median heading error [deg], speed ratio) of one prediction file."""
    z = np.load(npz)
    pred, true = z["vel_pred"], z["vel_gt"]
    walking = np.linalg.norm(true, axis=1) > min_speed
    if not walking.any():
        return float("nan"), float("nan")
    p, t = pred[walking], true[walking]
    turn = np.angle(np.exp(1j * (np.arctan2(p[:, 1], p[:, 0]) - np.arctan2(t[:, 1], t[:, 0]))))
    ratio = np.linalg.norm(p, axis=1).mean() / np.linalg.norm(t, axis=1).mean()
    return float(np.degrees(np.median(np.abs(turn)))), float(ratio)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("folders", nargs="+", type=Path, help="evaluation folders (with predictions/*.npz)")
    args = ap.parse_args()
    for folder in args.folders:
        files = sorted((folder / "predictions").glob("*.npz"))
        if not files:
            raise SystemExit(f"walk_heading_errors.py: {folder}: no predictions/*.npz (an imot evaluate folder?)")
        cells = [f"{f.stem} {h:.0f} deg x{r:.2f}" for f in files for h, r in [walk_errors(f)]]
        print(f"{folder}: " + "; ".join(cells))


if __name__ == "__main__":
    main()
