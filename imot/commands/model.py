"""``imot model list`` and ``imot model info``: the registered networks and their computation figures.

Generic over :mod:`imot.models.registry`, so baselines registered by their own modules work the same way.
``info`` prints the parameter count, the FLOPs of one window (``torch.utils.flop_counter``) and the median CPU
latency of a batch of 128 windows and of one window (the paper's computation table); the window is 1 s at the
chosen rate (T = 100 or 200). Ablations are presets of the same name (``--ablation vii`` = ``--preset vii``).
"""

from __future__ import annotations

import argparse
import json

from imot.commands import _args


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("model", help="list networks; parameters, FLOPs and CPU latency of one")
    sub = parser.add_subparsers(dest="model_command", metavar="ACTION")

    p_list = sub.add_parser("list", help="registered networks and their presets")
    p_list.set_defaults(func=_list)

    p_info = sub.add_parser("info", help="parameters, FLOPs per window, median CPU latency (batch 128 and 1)")
    p_info.add_argument("--model", default="imot", help="registered network name (default imot)")
    group = p_info.add_mutually_exclusive_group()
    group.add_argument("--preset", default=None, help="named preset (default: the config's defaults)")
    group.add_argument("--ablation", default=None, help="ablation configuration (imot: i ... xv)")
    p_info.add_argument("--rate", type=int, choices=(100, 200), default=200, help="sample rate [Hz]; T = rate")
    p_info.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                        help="override a config field (repeatable), e.g. --set ffn=1024")
    p_info.add_argument("--repeats", type=_args.positive_int, default=10, help="timed runs per latency figure (median)")
    p_info.add_argument("--threads", type=_args.nonneg_int, default=0,
                        help="torch CPU threads (0: leave torch's default)")
    p_info.add_argument("--json", action="store_true", help="print one JSON object")
    p_info.set_defaults(func=_info)

    p_diag = sub.add_parser("diagnose", help="a trained run's decoder statistics and gradient norms on a split")
    p_diag.add_argument("--run", required=True, help="run folder (or checkpoint file)")
    p_diag.add_argument("--list", default=None, help="split list (default: the run's validation list)")
    p_diag.add_argument("--root", default=None, help="dataset root (default: the run's)")
    p_diag.add_argument("--batches", type=_args.int_at_least(1), default=20,
                        help="batches of 128 windows to average over (>= 1)")
    p_diag.add_argument("--json", action="store_true", help="print one JSON object")
    p_diag.set_defaults(func=_diagnose)
    p_pack = sub.add_parser("pack", help="a run's best checkpoint without its training state (for shipping)")
    p_pack.add_argument("--run", required=True, help="run folder (best checkpoint) or checkpoint file")
    p_pack.add_argument("--out", required=True, help="packed checkpoint file to write")
    p_pack.add_argument("--int8", action="store_true",
                        help="store weight matrices as int8 with a scale per row (about a quarter of the size)")
    p_pack.set_defaults(func=_pack)
    parser.set_defaults(func=lambda args: (parser.print_help(), 2)[1])


def _pack(args: argparse.Namespace) -> int:
    from imot.fileio import check_output_file
    from imot.training.checkpoint import pack_checkpoint, resolve_checkpoint

    src = resolve_checkpoint(args.run)
    out = check_output_file(args.out, [src], "--out")
    pack_checkpoint(src, out, int8=args.int8)
    print(f"packed {src} -> {out} ({out.stat().st_size / 1e6:.1f} MB, was {src.stat().st_size / 1e6:.1f} MB)")
    return 0


def _list(args: argparse.Namespace) -> int:
    from imot.models.registry import models

    for name, spec in sorted(models().items()):
        print(f"{name:14s} {spec.description}")
        print(f"{'':14s} presets: {', '.join(spec.presets) or '-'}")
    return 0


def _info(args: argparse.Namespace) -> int:
    import torch

    from imot.config import apply_overrides
    from imot.models.common import count_parameters, cpu_latency_ms, flops_per_window
    from imot.models.registry import build_model, model_config

    preset = args.ablation if args.ablation is not None else args.preset
    with _args.as_usage_error():  # the settings' own checks, in the config and the model's constructor
        cfg = apply_overrides(model_config(args.model, preset), args.overrides)
        model = build_model(args.model, cfg, args.rate)  # 1 s windows: T = rate
    if args.threads > 0:
        torch.set_num_threads(args.threads)
    window = args.rate
    result = {
        "model": args.model,
        "preset": preset,
        "rate_hz": args.rate,
        "params": count_parameters(model),
        "flops_per_window": flops_per_window(model, window),
        "latency_ms_b128": cpu_latency_ms(model, window, batch=128, repeats=args.repeats),
        "latency_ms_b1": cpu_latency_ms(model, window, batch=1, repeats=max(args.repeats, 30)),
    }
    if args.json:
        print(json.dumps(result))
    else:
        print(
            f"{args.model} preset={preset or 'default'} rate={args.rate} Hz (T={window}): "
            f"params {result['params'] / 1e6:.2f} M, FLOPs/window {result['flops_per_window'] / 1e9:.3f} G, "
            f"CPU latency {result['latency_ms_b128']:.1f} ms (batch 128), {result['latency_ms_b1']:.2f} ms (batch 1)"
            f" [{torch.get_num_threads()} threads]"
        )
    return 0


def _diagnose(args: argparse.Namespace) -> int:
    from imot.training.diagnose import diagnose_run

    result = diagnose_run(args.run, list_file=args.list, root=args.root, batches=args.batches)
    if args.json:
        print(json.dumps(result))
        return 0
    print(f"{result['run']}: {result['windows']} windows of {result['list']}")
    for key, value in result["statistics"].items():
        print(f"  {key:<16} {value:.5g}")
    for key, value in result["grad_norms"].items():
        print(f"  grad_norm/{key:<6} {value:.4g}")
    return 0
