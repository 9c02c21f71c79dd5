"""`dcw report`: rebuild a campaign's report from stored results, without rerunning anything."""
from __future__ import annotations

import json
from pathlib import Path

from dem_cases.campaign import damaged_campaign_json, is_campaign_output
from dem_cases.campaign_runner import write_report
from dem_cases.errors import DemInputError

NAME = "report"
HELP = "rebuild RUNDIR/report/index.html, summary.json and table.csv from stored results"
DESCRIPTION = """\
Rebuilds RUNDIR/report/ from the stored results of a campaign output directory. RUNDIR must be a
campaign output (its campaign.json was written by dcw campaign): the page is never written into a
directory of someone else's, nor through a report/ that links elsewhere. Every finished case's files
are checked against the checksums recorded when they were written; a case that fails is listed
(on the page and here) with the reason, and none of its numbers are shown."""


def add_arguments(parser):
    parser.add_argument("rundir", metavar="RUNDIR", help="a campaign output directory (runs/NAME)")
    parser.add_argument("--json", action="store_true", help="print the paths and counts as JSON")


def run(args) -> int:
    rundir = Path(args.rundir)
    if not rundir.is_dir():
        raise DemInputError(f"RUNDIR {rundir}: not a directory; give a campaign output directory (runs/NAME)")
    damage = damaged_campaign_json(rundir)
    if damage is not None:
        raise DemInputError(f"RUNDIR {rundir}: its campaign.json is damaged ({damage}); run the campaign file again "
                            f"(dcw campaign FILE): it rewrites campaign.json and checks every case; nothing was "
                            f"written")
    if (rundir / "campaign.json").is_file() and not is_campaign_output(rundir):
        raise DemInputError(f"RUNDIR {rundir}: its campaign.json is not one written by dcw campaign (malformed or "
                            f"foreign); nothing was written")
    paths = write_report(rundir, "RUNDIR")
    counts = json.loads(paths["summary"].read_text())  # (just written: the numbers of the page)
    out = {k: str(v) for k, v in paths.items()} | {k: counts[k] for k in ("n_cases", "done", "failed", "damaged")}
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        print(f"report: {paths['html']}\nsummary: {paths['summary']}\n{counts['n_cases']} cases: {counts['done']} done, "
              f"{counts['failed']} failed" + (f", {len(counts['damaged'])} not shown (damaged)" if counts["damaged"] else ""))
        for d in counts["damaged"]:
            print(f"  not shown: {d['label']}: {d['reason']}")
    return 0
