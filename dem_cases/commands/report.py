"""`dcw report`: rebuild a campaign's report from stored results, without rerunning anything."""
from __future__ import annotations

import json

NAME = "report"
HELP = "rebuild RUNDIR/report/index.html, summary.json and table.csv from stored results"


def add_arguments(parser):
    parser.add_argument("rundir", metavar="RUNDIR", help="a campaign output directory (runs/NAME)")
    parser.add_argument("--json", action="store_true", help="print the paths and counts as JSON")


def run(args) -> int:
    from reports.page import build_report, load_results, summarise

    paths = build_report(args.rundir)
    meta, cases = load_results(args.rundir)
    counts = summarise(meta, cases)
    out = {k: str(v) for k, v in paths.items()} | {"n_cases": counts["n_cases"], "done": counts["done"],
                                                  "failed": counts["failed"]}
    print(json.dumps(out, indent=2) if args.json else f"report: {paths['html']}\nsummary: {paths['summary']}")
    return 0
