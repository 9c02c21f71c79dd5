"""`dcw report`: rebuild a campaign's report from stored results, without rerunning anything."""
from __future__ import annotations

import json
from pathlib import Path

from dem_cases.atomic import write_text_atomic
from dem_cases.campaign import is_campaign_output
from dem_cases.errors import DemInputError
from reports.page import build_report, load_results, summarise

NAME = "report"
HELP = "rebuild RUNDIR/report/index.html, summary.json and table.csv from stored results"
DESCRIPTION = """\
Rebuilds RUNDIR/report/ from the stored results of a campaign output directory. RUNDIR must be a
campaign output (its campaign.json was written by dcw campaign): the page is never written into a
directory of someone else's."""


def add_arguments(parser):
    parser.add_argument("rundir", metavar="RUNDIR", help="a campaign output directory (runs/NAME)")
    parser.add_argument("--json", action="store_true", help="print the paths and counts as JSON")


def run(args) -> int:
    rundir = Path(args.rundir)
    if not rundir.is_dir():
        raise DemInputError(f"RUNDIR {rundir}: not a directory; give a campaign output directory (runs/NAME)")
    if (rundir / "campaign.json").is_file() and not is_campaign_output(rundir):
        raise DemInputError(f"RUNDIR {rundir}: its campaign.json is not one written by dcw campaign (malformed or "
                            f"foreign); nothing was written")
    paths = build_report(rundir, write_text_atomic)
    meta, cases = load_results(rundir)
    counts = summarise(meta, cases)
    out = {k: str(v) for k, v in paths.items()} | {"n_cases": counts["n_cases"], "done": counts["done"],
                                                  "failed": counts["failed"]}
    print(json.dumps(out, indent=2) if args.json else f"report: {paths['html']}\nsummary: {paths['summary']}")
    return 0
