"""The network shipped in the package: small, safe to load, and usable by predict and stream without a run."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest
from conftest import SHARED_DATA

from imot.cli import main as cli_main
from imot.pretrained import CHECKPOINT
from imot.training import load_checkpoint, load_model_from_run


def test_shipped_checkpoint_is_small_packed_and_loads_weights_only():
    assert CHECKPOINT.is_file() and CHECKPOINT.stat().st_size < 1 << 20  # weights stay out of the repo
    state = load_checkpoint(CHECKPOINT)  # weights_only=True inside
    assert state["model_name"] == "imot" and "optimizer" not in state
    model, cfg = load_model_from_run(CHECKPOINT)
    assert cfg["data"]["format"] == "ronin" and "sim_pre" in Path(cfg["data"]["root"]).name  # simulated walks only
    assert int(cfg["window"]) == 100 and float(cfg["rate_hz"]) == pytest.approx(100.0, rel=1e-6)


def test_pretrained_is_exclusive_with_other_sources(tmp_path, capsys):
    rc = cli_main(["predict", "--pretrained", "--run", str(tmp_path), "--input", str(tmp_path),
                   "--out", str(tmp_path / "t.csv")])
    assert rc == 2 and "--pretrained" in capsys.readouterr().err


@pytest.mark.skipif(not (SHARED_DATA / "ronin_unannotated").is_dir(), reason="needs ../shared/data/ronin_unannotated")
def test_predict_pretrained_on_the_shared_phone_walk(tmp_path, capsys):
    out = tmp_path / "walk.csv"
    walk = SHARED_DATA / "ronin_unannotated" / "walk_square_desk_to_desk"
    assert cli_main(["predict", "--pretrained", "--input", str(walk), "--out", str(out), "--device", "cpu"]) == 0
    assert "resampled from 200 Hz" in capsys.readouterr().out
    rows = list(csv.DictReader(out.open()))
    assert len(rows) > 4000 and out.with_suffix(".png").stat().st_size > 0
    xs, ys = [float(r["x_m"]) for r in rows], [float(r["y_m"]) for r in rows]
    span = max(max(xs) - min(xs), max(ys) - min(ys))
    assert 1.0 < span < 60.0  # a walk of 47 s moves, and not faster than a runner
