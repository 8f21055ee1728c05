"""``imot export``: a trained network (checkpoint file or run folder) to a self-contained ONNX file.

``imot export --checkpoint F --onnx OUT.onnx [--opset N]``; the file's metadata holds the window length, rate,
channel order and model name (see :mod:`imot.deploy.onnx_export`). ``--check`` compares ONNX Runtime's output
with PyTorch's on random windows and fails above 1e-4.
"""

from __future__ import annotations

import argparse
import time

from imot.commands import _args
from imot.errors import ImotError


def opset(text: str) -> int:
    """An opset the exporter can write (checked against the installed onnx package)."""
    from imot.deploy.opsets import MIN_OPSET, max_opset

    return _args.int_at_least(MIN_OPSET, max_opset())(text)


def register(sub: argparse._SubParsersAction) -> None:
    from imot.deploy.opsets import DEFAULT_OPSET

    p = sub.add_parser("export", help="export a trained network to ONNX (dynamic batch axis)", description=__doc__,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--checkpoint", required=True, help="checkpoint file or run folder (best checkpoint)")
    p.add_argument("--onnx", required=True, help="ONNX file to write")
    p.add_argument("--opset", type=opset, default=DEFAULT_OPSET,
                   help=f"ONNX opset, 18 up to the installed onnx's newest (default {DEFAULT_OPSET})")
    p.add_argument("--check", action="store_true", help="verify ONNX Runtime against PyTorch on random windows")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import numpy as np
    import torch

    from imot.deploy.onnx_export import export_checkpoint
    from imot.deploy.onnx_runtime import OnnxModel
    from imot.fileio import check_output_file
    from imot.training.checkpoint import resolve_checkpoint
    from imot.training.plugins import load_plugins

    load_plugins()
    ckpt = resolve_checkpoint(args.checkpoint)
    check_output_file(args.onnx, [args.checkpoint, ckpt], "--onnx")
    t0 = time.perf_counter()
    path, model, cfg = export_checkpoint(args.checkpoint, args.onnx, opset=args.opset)
    size = path.stat().st_size / 1e6
    print(f"{cfg['model']} (T={cfg['window']}, {float(cfg['rate_hz']):g} Hz) -> {path} ({size:.1f} MB, "
          f"{time.perf_counter() - t0:.1f} s)")
    if args.check:
        x = torch.randn(4, 6, int(cfg["window"]), generator=torch.Generator().manual_seed(0))
        with torch.no_grad():
            ref = {k: v.numpy() for k, v in model(x).items()}
        got = OnnxModel(path).run_numpy(x.numpy())
        worst = max(float(np.abs(ref[k] - got[k]).max()) for k in got)
        print(f"check: max |onnx - torch| = {worst:.2e} over {', '.join(got)}")
        if worst > 1e-4:
            raise ImotError(f"{path}: ONNX output differs from PyTorch by more than 1e-4")
    return 0
