"""The data commands: labels, stats, runs, settings."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from prepare.settings import SETTINGS, Settings


def add_commands(sub, commands: dict) -> None:
    """Add this module's sub-commands to ``sub`` and their functions to ``commands``."""
    lab = sub.add_parser("labels", help="import or export labels")
    lsub = lab.add_subparsers(dest="labels_command", required=True, metavar="ACTION")
    li = lsub.add_parser(
        "import",
        help="import labels from CSV: run_id,start_ns,end_ns,verdict[,label_id,onset_ns,"
        "offset_ns,legs,annotator] (a row per slip span)",
    )
    li.add_argument("file", type=Path, metavar="FILE.csv")
    le = lsub.add_parser("export", help="export the labels")
    le.add_argument("--format", choices=("csv", "json", "parquet", "mcap"), default="csv")
    le.add_argument("-o", "--out", type=Path, required=True, metavar="FILE")

    st = sub.add_parser("stats", help="effort reduction, review progress, recall, agreement")
    st.add_argument("--json", action="store_true", help="print as JSON")

    r = sub.add_parser("runs", help="list ingested runs")
    r.add_argument("--json", action="store_true", help="print as JSON")

    sub.add_parser("settings", help="print every setting with its value and help")
    commands.update({"labels": _labels, "stats": _stats, "runs": _runs, "settings": _settings})


def _labels(args: argparse.Namespace, settings: Settings) -> int:
    # here, not at the top: `prepare --help` loads none of the pipeline
    from prepare.db import connect
    from prepare.review import SpanLimits, export, import_csv

    db = connect(settings, migrate=True)
    if args.labels_command == "import":
        # here, not at the top: `prepare --help` loads none of the pipeline
        from prepare.jobs import after_import

        text = args.file.read_text(encoding="utf-8")
        out = import_csv(db, text, limits=SpanLimits.of(settings))
        queued = after_import(db, settings)
        if "retrain_job" in queued:
            print("queued a retraining job for the new labels")
        for job in queued.get("operating_point_jobs", []):
            print(f"queued job {job}: choose the operating point from the audited slips")
        print(
            f"{args.file}: {out['imported']} of {out['rows']} rows imported "
            "(the rest were there already)"
        )
    else:
        written = export(db, args.format, args.out)
        print(f"wrote {written['records']} records to {written['path']}")
    return 0


def _stats(args: argparse.Namespace, settings: Settings) -> int:
    # here, not at the top: `prepare --help` loads none of the pipeline
    from prepare.db import connect
    from prepare.review import SpanLimits, over_bounds
    from prepare.stats import compute_stats

    db = connect(settings, migrate=True)
    st = compute_stats(db, settings=settings)
    odd = over_bounds(db, SpanLimits.of(settings))
    if args.json:
        print(json.dumps({**st, "labels_over_bounds": odd}))
        return 0
    o = st["overall"]
    er = "-" if o["effort_reduction"] is None else f"{o['effort_reduction']:.1%}"
    rec = o["detector_recall"]
    recall = (
        rec.get("why", "not measured yet")
        if rec["estimate"] is None
        else f"{rec['estimate']:.1%} (95% CI {rec['ci95'][0]:.1%}-{rec['ci95'][1]:.1%})"
    )
    print(
        f"{o['runs']} runs, effort reduction {er}, items {o['items_reviewed']} reviewed / "
        f"{o['items_left']} left, {o['confirmed_slips']} confirmed slips, detector recall "
        f"{recall}"
    )
    if any(odd.values()):
        print(
            f"labels stored before today's bounds, kept as they are: {odd['too_many_spans']} "
            f"with more than {SpanLimits.of(settings).spans} spans (PREPARE_MAX_SPANS), "
            f"{odd['short_spans']} with a span under 30 ms, {odd['long_ranges']} on a free "
            f"range over {settings.max_range_s:g} s (PREPARE_MAX_RANGE_S)"
        )
    return 0


def _runs(args: argparse.Namespace, settings: Settings) -> int:
    # here, not at the top: `prepare --help` loads none of the pipeline
    from prepare.db import connect
    from prepare.ingest import list_runs

    runs = [r.to_dict() for r in list_runs(connect(settings, migrate=True))]
    if args.json:
        print(json.dumps(runs))
    for r in [] if args.json else runs:
        print(
            f"{r['id']:>4}  {r['file_name']:<40} {r['format']:<8} {r['duration_s']:>8.1f} s  "
            f"{r['site'] or '-'}"
        )
    return 0


def _settings(_args: argparse.Namespace, settings: Settings) -> int:
    for s in SETTINGS:
        print(f"{s.env}={getattr(settings, s.name)}\n    {s.help}")
    return 0
