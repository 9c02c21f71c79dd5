"""What `dcw campaign` says while it runs: each case of a parallel run as it starts, then as it ends."""
import json
import os
import time

from dem_cases import campaign_runner
from dem_cases.campaign import STATUS_FILE, CaseSpec


def _case(directory, key):
    """A stand-in for a case's worker: a done status after a moment (no LIGGGHTS)."""
    time.sleep(0.5)
    (directory / STATUS_FILE).write_text(json.dumps({"state": "done", "pid": os.getpid(),
                                                     "wall_time_s": {"total": 0.5}}))


def test_parallel_cases_are_announced_as_they_start(tmp_path, monkeypatch):
    monkeypatch.setattr(campaign_runner, "_worker_main",
                        lambda spec, directory, key, rerun: _case(tmp_path / key, key))
    todo = []
    for seed in (1, 2):
        (tmp_path / f"c{seed}").mkdir()
        todo.append((CaseSpec(scene="inclined", material="paper", size="small", seed=seed), f"c{seed}",
                     tmp_path / f"c{seed}"))
    lines = []
    campaign_runner._run_local(todo, cores=2, say=lambda text, **_: lines.append(text), damaged={})
    started = [i for i, line in enumerate(lines) if line.strip().startswith("started ")]
    ended = [i for i, line in enumerate(lines) if line.endswith("s)") and ": done" in line]
    assert len(started) == len(ended) == 2 and max(started) < min(ended), lines
    assert "inclined[paper,small,seed=1]" in lines[started[0]]


def test_the_end_names_the_page_the_summary_and_the_table(tmp_path, monkeypatch, capsys):
    from dem_cases.cli import main
    from dem_cases.commands import campaign as command
    report = tmp_path / "runs" / "report"
    monkeypatch.setattr(command, "run_campaign", lambda campaign, **_: {
        "failed": 0, "html": str(report / "index.html"), "summary": str(report / "summary.json"),
        "csv": str(report / "table.csv")})
    path = tmp_path / "c.toml"
    path.write_text('[campaign]\nname = "c"\noutput = "runs"\n\n[[case]]\nscene = "inclined"\nmaterial = "paper"\n'
                    'size = "small"\n')
    assert main(["campaign", str(path)]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[-3:] == [f"report: {report / 'index.html'}", f"summary: {report / 'summary.json'}",
                        f"table: {report / 'table.csv'}"]
