"""The side-by-side driver against MercuryCG (benchmarks/_side_by_side.py; MercuryCG itself is
built by hand, so only the driver's own logic is tested here): the commands it times, that the
dcw commands it builds run, and the ratios of its table."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))
from benchmarks import _side_by_side as sbs  # noqa: E402


def test_commands_cover_every_task_with_its_flags(tmp_path):
    tasks = sbs.commands("/opt/MercuryCG", tmp_path / "case", tmp_path / "out", before=tmp_path / "old")
    assert len(tasks) == 2 * 2 * 4  # modes x kinds x (MercuryCG, two dcw kernels, the earlier revision)
    for (mode, kind, tool), (argv, cwd, out) in tasks.items():
        if tool == "mercurycg":
            assert argv[0] == "/opt/MercuryCG" and ("-timeaverage" in argv) == (mode == "time")
            assert argv[1].endswith("case" if kind == "contacts" else "particles") and cwd is None
            continue
        assert argv[argv.index("--average") + 1] == mode
        assert ("--contacts" in argv) == (kind == "contacts")
        assert argv[argv.index("--fields") + 1].endswith("contact_stress") == (kind == "contacts")
        kernel, sampling = argv[argv.index("--kernel") + 1], argv[argv.index("--sampling") + 1]
        assert (kernel, sampling) == (("lucy_radial", "node") if "radial" in tool else ("lucy", "cell"))
        assert (cwd == tmp_path / "old") == (tool == sbs.BEFORE)
        assert Path(argv[argv.index("--out") + 1]) == out
    outs = [out for _, _, out in tasks.values()]
    assert len(set(outs)) == len(outs)  # no two tasks write one file
    assert len(sbs.commands(None, tmp_path, tmp_path, modes=("time",))) == 2 * 2


def test_the_dcw_commands_it_builds_run(tmp_path):
    """The case, written small, and the time-averaged contact task of both kernels: exit 0 and a
    fields file each (a flag the command line does not know would fail here)."""
    from benchmarks import _cg_case

    case = _cg_case.side_by_side_case(n=300, frames=2)
    _cg_case.write_liggghts(case, tmp_path)
    tasks = sbs.commands(None, tmp_path, tmp_path, modes=("time",))
    for tool in ("dcw lucy_radial node", "dcw lucy cell"):
        argv, cwd, out = tasks[("time", "contacts", tool)]
        argv = [a if a != "64" else "8" for a in argv]  # a small grid for 300 particles
        proc = subprocess.run(argv, capture_output=True, text=True, cwd=cwd, timeout=300)
        assert proc.returncode == 0, proc.stderr[-2000:]
        assert out.stat().st_size > 0


def test_table_ratios_are_the_first_tools_time_over_each_other():
    rows = []
    for mode in sbs.MODES:
        for kind in sbs.KINDS:
            for tool, wall in (("mercurycg", 6.0), ("dcw lucy_radial node", 2.0), ("dcw lucy cell", 1.5)):
                rows.append(dict(mode=mode, kind=kind, tool=tool, wall_s_per_frame=wall, cpu_s_per_frame=wall / 2))
    text = sbs.table(dict(frames=5, reps=3, load_average_1min=[1.0, 2.0], cores=2, rows=rows))
    lines = [line for line in text.splitlines() if line.startswith("| time-averaged, particles")]
    assert len(lines) == 1
    cells = [c.strip() for c in lines[0].strip("|").split("|")]
    assert cells[1] == "6 / 3" and cells[3] == "**3.00**" and cells[5] == "**4.00**"
    assert "medians of 3 interleaved runs" in text


def test_a_bad_checkout_is_refused(tmp_path, capsys):
    (tmp_path / "case.dump").write_text("ITEM: TIMESTEP\n0\n")
    with pytest.raises(SystemExit) as e:
        sbs.main(["--case", str(tmp_path), "--before", str(tmp_path / "nowhere")])
    assert e.value.code == 2 and "--before" in capsys.readouterr().err


def test_a_run_that_writes_much_to_stderr_is_timed_not_blocked():
    """stderr goes to a file: 1 MB of it (beyond a pipe's buffer) neither blocks the child nor is
    lost when the run fails."""
    code = "import sys; sys.stderr.write('x' * (1 << 20) + 'END'); sys.exit({})"
    wall, cpu = sbs.timed([sys.executable, "-c", code.format(0)], env=None)
    assert wall > 0 and cpu > 0
    with pytest.raises(RuntimeError, match="exited 3: x+END$"):
        sbs.timed([sys.executable, "-c", code.format(3)], env=None)
