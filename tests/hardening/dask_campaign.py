"""Run a campaign file on a Dask LocalCluster with 2 workers (a subprocess of the load test)."""
import json
import sys

import distributed

from dem_cases.campaign import load_campaign
from dem_cases.campaign_runner import run_campaign
from dem_cases.pipeline import validate_case

if __name__ == "__main__":
    campaign = load_campaign(sys.argv[1], validate_params=validate_case)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        summary = run_campaign(campaign, executor="dask", client=client, progress=False)
    print(json.dumps(summary))
