"""``imot report DIR... [--out OUT]``: compare several methods' evaluation folders.

Writes OUT/comparison.md, OUT/comparison.csv, and per dataset and test list OUT/cdf_<dataset>_<list>.png (ATE,
T-RTE, D-RTE over sequences, a curve per method), OUT/pde_<dataset>_<list>.png (PDE box plot) and
OUT/overlay_<dataset>_<list>/<sequence>.png (the ground truth and every method's trajectory on one map, one per
sequence that every method evaluated). OUT/report.html holds the table and every figure in one self-contained
page (images embedded), which opens in a browser without a server.
"""

from __future__ import annotations

import argparse

from imot.commands import _args


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("report", help="compare evaluation folders: tables and plots",
                              description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("dirs", nargs="+", metavar="DIR",
                   help="evaluation folders (with metrics.json) or folders above them")
    p.add_argument("--out", default="report", help="output folder (default: ./report)")
    p.add_argument("--decimals", type=_args.int_at_least(0, 12), default=2,
                   help="decimals in the markdown table, 0 .. 12 (default 2)")
    p.add_argument("--no-overlays", action="store_true", help="skip the per-sequence trajectory overlays")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from imot.data.errors import DataError
    from imot.evaluation.output import safe_name
    from imot.fileio import atomic_write_text, check_output_dir
    from imot.report.html import HtmlFigure, table_html, write_html_report
    from imot.report.overlays import write_overlays
    from imot.report.plots import cdf_plot, pde_box_plot
    from imot.report.tables import collect_evaluations, comparison_rows, groups_of, methods_of, to_csv, to_markdown

    out = check_output_dir(args.out, args.dirs, "--out", writes=("comparison.md", "comparison.csv"))
    evals = collect_evaluations(args.dirs)
    out.mkdir(parents=True, exist_ok=True)
    methods = methods_of(evals)
    rows = comparison_rows(evals, decimals=args.decimals)
    md = to_markdown(rows, methods, decimals=args.decimals)
    atomic_write_text(out / "comparison.md", md)
    atomic_write_text(out / "comparison.csv", to_csv(rows, methods))
    written = [out / "comparison.md", out / "comparison.csv"]
    figures: list[HtmlFigure] = []
    for ds, tl in groups_of(evals):
        group = [e for e in evals if (e.dataset, e.test_list) == (ds, tl)]
        tag = f"{safe_name(ds)}_{safe_name(tl)}"
        section = f"{ds} - {tl}"
        values = {m: {e.method: e.values(m) for e in group} for m in ("ate", "t_rte", "d_rte")}
        cdf_plot(out / f"cdf_{tag}.png", values, f"{ds} - {tl}: cumulative distribution over sequences")
        pde_box_plot(out / f"pde_{tag}.png", {e.method: e.values("pde") for e in group}, f"{ds} - {tl}: PDE")
        written += [out / f"cdf_{tag}.png", out / f"pde_{tag}.png"]
        figures += [HtmlFigure(out / f"cdf_{tag}.png", f"cdf_{tag}.png", section,
                               "Cumulative distribution over the sequences of ATE, T-RTE and D-RTE"),
                    HtmlFigure(out / f"pde_{tag}.png", f"pde_{tag}.png", section, "PDE per sequence")]
        if args.no_overlays:
            continue
        try:
            overlays = write_overlays(group, out / f"overlay_{tag}", section)
        except (OSError, DataError) as exc:  # an evaluation folder without its predictions files
            print(f"imot report: note: no trajectory overlays for {section}: {exc}")
            continue
        if overlays:
            written.append(out / f"overlay_{tag}")
        figures += [HtmlFigure(o.path, f"overlay_{tag}/{o.path.name}", f"{section}: trajectories",
                               f"{o.sequence}: ground truth and every method (median ATE {o.median_ate:.2f} m)")
                    for o in overlays]
    page = write_html_report(out / "report.html", "imot comparison report",
                             f"{len(evals)} evaluations of {len(methods)} methods ({', '.join(methods)}). "
                             "Metrics in metres, PDE in %; means over each test list's sequences; best per row "
                             "in bold.", table_html(rows, methods, args.decimals), figures)
    written.append(page)
    print(md)
    print(f"{len(evals)} evaluations of {len(methods)} methods; wrote:")
    for p in written:
        print(f"  {p}")
    return 0
