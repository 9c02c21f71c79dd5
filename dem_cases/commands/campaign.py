"""`dcw campaign`: run a DEM-versus-continuum campaign and write its report."""
from __future__ import annotations

import dataclasses
import json
from pathlib import Path

from dem_cases.campaign import check_output_writable, check_ranks, load_campaign
from dem_cases.campaign_runner import campaign_dem_root, plan, run_campaign
from dem_cases.errors import DemInputError
from dem_cases.pipeline import dem_directory, validate_case
from dem_cases.scenes.base import resolve_material

NAME = "campaign"
HELP = "run a campaign file (DEM -> CG -> fits -> continuum -> report), reusing finished cases"
DESCRIPTION = """\
Runs every case of CAMPAIGN.toml (see dem_cases/campaigns/default.toml and the README): the DEM
run, coarse-graining, fits, the continuum solves with nu and lambda from the kernel (g = 1), from
the measured contacts and from the best fit, and the comparison record; then writes
<output>/report/index.html, summary.json and table.csv. The whole file is validated before anything
runs; relative paths in it are relative to the file's directory. Finished cases (same input hash,
every file matching its recorded checksum) are reused; a damaged one is run again and listed; a
killed campaign resumes where it stopped; a failed case is recorded with its error and the others
go on. One campaign at a time per output directory: a second one is refused, naming the first."""


def add_arguments(parser):
    parser.add_argument("campaign", metavar="CAMPAIGN.toml", help="campaign file")
    parser.add_argument("--executor", choices=("local", "dask"), help="override campaign.executor")
    parser.add_argument("--scheduler", metavar="ADDRESS", help="dask scheduler address (executor dask)")
    parser.add_argument("--output", metavar="DIR", help="override campaign.output (relative to the working directory)")
    parser.add_argument("--max-cases", type=int, metavar="N",
                        help="refuse a campaign of more than N cases (default campaign.max_cases, else 1000)")
    parser.add_argument("--allow-oversubscribe", action="store_true",
                        help="allow np above the cores (up to 4 ranks per core)")
    parser.add_argument("--check", action="store_true", help="validate the file and list the cases; run nothing")
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")


def run(args) -> int:
    if args.max_cases is not None and args.max_cases < 1:
        raise DemInputError(f"--max-cases {args.max_cases}: must be a positive integer")
    campaign = load_campaign(args.campaign, validate_params=validate_case, max_cases=args.max_cases)
    if args.output is not None:
        if not args.output.strip():
            raise DemInputError("--output '': must be a non-empty directory path")
        campaign = dataclasses.replace(campaign, output=Path(args.output))
    if args.allow_oversubscribe:
        campaign = dataclasses.replace(campaign, allow_oversubscribe=True, cases=tuple(
            dataclasses.replace(s, allow_oversubscribe=True) for s in campaign.cases))
    check_output_writable(campaign.output)
    if (args.executor or campaign.executor) == "local":
        check_ranks(campaign)
    if args.check:
        rows = [{"label": s.label(), "key": k, "dir": str(d),
                 "dem_dir": str(dem_directory(s, campaign_dem_root(d), resolve_material(s.material)))}
                for s, k, d in plan(campaign)]
        print(json.dumps(rows, indent=2) if args.json else "\n".join(
            f"{r['key']}  {r['label']}  DEM store {r['dem_dir']}/run.h5" for r in rows))
        return 0
    summary = run_campaign(campaign, executor=args.executor, scheduler=args.scheduler, progress=not args.json)
    if args.json:
        print(json.dumps(summary, indent=2, default=str))
    else:
        print(f"report: {summary.get('html')}\nsummary: {summary.get('summary')}\ntable: {summary.get('csv')}")
    return 1 if summary["failed"] else 0
