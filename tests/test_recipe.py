"""``imot recipe``: training on one's own recordings, optionally after simulator pre-training; reruns reuse steps."""

from __future__ import annotations

import json

from _training_synth import make_walk, write_ronin_folder

from imot.cli import main as cli_main
from imot.training import load_checkpoint


def _recipe_argv(tmp_path) -> tuple[list[str], str]:
    """Two tiny recordings of one's own (train, val) and the recipe's quick command line over them."""
    root = tmp_path / "mine"
    for i in range(2):
        write_ronin_folder(root / f"w{i}", make_walk(1500, rate=100.0, seed=i, name=f"w{i}"))
    (root / "train.txt").write_text("w0\n")
    (root / "val.txt").write_text("w1\n")
    argv = ["recipe", "--dataset", "ronin", "--root", str(root), "--train-list", str(root / "train.txt"),
            "--val-list", str(root / "val.txt"), "--out", str(tmp_path / "recipe"), "--set", "train.epochs=1",
            "--set", "train.max_train_batches=2", "--set", "train.batch_size=16", "--threads", "1",
            "--device", "cpu", "--quiet", "--cache-dir", ""]
    return argv, str(root)


def test_recipe_pretrains_on_simulated_walks_and_finetunes_from_them(tmp_path, capsys):
    argv, root = _recipe_argv(tmp_path)
    argv += ["--pretrain", "--sim-subjects", "2", "--sim-minutes", "0.5", "--held-walkers", "1", "--held-minutes",
             "0.5"]
    out = tmp_path / "recipe"
    assert cli_main(argv) == 0
    assert "imot predict --run" in capsys.readouterr().out
    info = json.loads(next((out / "sim").glob("*/info.json")).read_text())
    assert info["rate_hz"] == 100.0  # simulated at the recordings' rate
    pre = json.loads((out / "pretrain" / "config.json").read_text())
    ft = json.loads((out / "network" / "config.json").read_text())
    assert pre["data"]["format"] == "ronin" and pre["data"]["root"].endswith("sim")
    assert pre["data"]["window"]["acc_gain_range"] == 2.0  # sensor augmentation in pre-training
    assert ft["train"]["init_from"] == str((out / "pretrain" / "checkpoint_last.pt").resolve())
    assert ft["train"]["lr"] == 3e-4 and ft["data"]["root"] == root
    assert ft["model_config"] == pre["model_config"] and ft["preset"] == "i"
    # the held walks are mixed into the fine-tuning, not the pre-training
    assert ft["data"]["mix_root"] == str((out / "held").resolve()) and pre["data"]["mix_root"] == ""
    stamp = (out / "network" / "checkpoint_best.pt").stat().st_mtime
    assert cli_main(argv) == 0  # every step finished: nothing retrained
    assert (out / "network" / "checkpoint_best.pt").stat().st_mtime == stamp
    assert load_checkpoint(out / "network" / "checkpoint_best.pt")["model_name"] == "imot"


def test_recipe_without_pretraining_trains_on_the_recordings_with_augmentation(tmp_path):
    argv, _ = _recipe_argv(tmp_path)
    out = tmp_path / "recipe"
    assert cli_main(argv + ["--held-walkers", "0"]) == 0
    cfg = json.loads((out / "network" / "config.json").read_text())
    assert not (out / "sim").exists() and not (out / "pretrain").exists() and not (out / "held").exists()
    assert cfg["data"]["mix_list"] == ""
    assert cfg["train"]["init_from"] == "" and cfg["train"]["lr"] == 1e-3
    assert cfg["data"]["window"]["gravity_tilt_deg"] == 5.0
