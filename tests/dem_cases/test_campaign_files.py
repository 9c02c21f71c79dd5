"""Campaign files: expansion, keys, and bad files that give one clear error and write nothing."""
import subprocess
import sys

import pytest

from dem_cases.campaign import CaseSpec, campaign_from_dict, case_key, code_version, load_campaign
from dem_cases.pipeline import validate_case


def test_sweeps_expand_as_cartesian_products():
    c = campaign_from_dict({"campaign": {"name": "t", "np": 2},
                            "case": [{"scene": "inclined", "size": "small", "material": ["paper", "glass"],
                                      "seeds": [1, 2], "sweep": {"theta_deg": [21, 23, 25]}}]})
    assert len(c.cases) == 2 * 2 * 3
    assert {s.params["theta_deg"] for s in c.cases} == {21, 23, 25}
    assert all(s.np == 2 for s in c.cases)
    assert str(c.output) == "runs/t"


def test_case_key_changes_with_input_and_not_with_ranks():
    spec = CaseSpec("inclined", "paper", "small", 1, {"theta_deg": 21})
    code = code_version()
    k = case_key(spec, {"a": 1}, code)
    assert k == case_key(CaseSpec("inclined", "paper", "small", 1, {"theta_deg": 21}, np=2), {"a": 1}, code)
    assert k != case_key(CaseSpec("inclined", "paper", "small", 2, {"theta_deg": 21}), {"a": 1}, code)
    assert k != case_key(spec, {"a": 2}, code)
    assert k != case_key(spec, {"a": 1}, code + "x")


BAD = [
    ('[[case]]\nscene = "tubee"\nsize = "small"\n', "unknown scene 'tubee'"),
    ('[[case]]\nscene = "tube"\nsize = "small"\nsweeep = {}\n', "did you mean 'sweep'"),
    ('[[case]]\nscene = "inclined"\nsize = "small"\n[case.sweep]\ntheta_deg = []\n', "empty sweep"),
    ('[[case]]\nscene = "inclined"\nsize = "small"\n[[case]]\nscene = "inclined"\nsize = "small"\n', "duplicate case"),
    ('[campaign]\nnp = 0\n[[case]]\nscene = "tube"\nsize = "small"\n', "campaign.np"),
    ('[campaign]\nexecutor = "slurm"\n[[case]]\nscene = "tube"\nsize = "small"\n', "campaign.executor"),
    ('[campaign]\n', "no [[case]]"),
    ('[[case]]\nscene = "tube"\n', "case[0].size: missing"),
    ('[[case]]\nscene = "inclined"\nsize = "huge"\n', "size 'huge'"),
    ('[[case]]\nscene = "inclined"\nsize = "small"\n[case.params]\ntheta_deg = 95.0\n', "theta_deg"),
    ('[[case]]\nscene = "inclined"\nsize = "small"\n[case.params]\nthetadeg = 20.0\n', "thetadeg"),
    ('[[case\nscene = "tube"\n', "malformed TOML"),
]


@pytest.mark.parametrize("text, expected", BAD)
def test_bad_campaign_files_exit_2_and_write_nothing(tmp_path, text, expected):
    path = tmp_path / "c.toml"
    out = tmp_path / "out"
    path.write_text(f'[campaign]\noutput = "{out}"\n' + text if not text.startswith("[campaign]") else
                    text.replace("[campaign]\n", f'[campaign]\noutput = "{out}"\n', 1))
    proc = subprocess.run([sys.executable, "-m", "dem_cases.cli", "campaign", str(path)], capture_output=True,
                          text=True, cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and expected in lines[0], lines
    assert "Traceback" not in proc.stderr
    assert not out.exists()


def test_unwritable_output_is_refused(tmp_path):
    blocker = tmp_path / "afile"
    blocker.write_text("x")
    path = tmp_path / "c.toml"
    path.write_text(f'[campaign]\noutput = "{blocker}/sub"\n[[case]]\nscene = "inclined"\nsize = "small"\n')
    proc = subprocess.run([sys.executable, "-m", "dem_cases.cli", "campaign", str(path)], capture_output=True, text=True)
    assert proc.returncode == 2 and "is a file" in proc.stderr
    assert blocker.read_text() == "x"


def test_shipped_campaigns_validate():
    from pathlib import Path
    for p in sorted(Path("dem_cases/campaigns").glob("*.toml")):
        c = load_campaign(p, validate_params=validate_case)
        assert c.cases


@pytest.mark.parametrize("spelling", ["name and path", "two files, one content", "ranks only"])
def test_one_case_spelled_twice_is_refused_before_anything_runs(tmp_path, spelling):
    """A material by name and by path, two files with the same content, or two cases that differ in
    their ranks only are one case (one key, one directory): two workers would run it at once."""
    from dem_cases.scenes.base import MATERIALS_DIR
    text = (MATERIALS_DIR / "paper.toml").read_text()
    (tmp_path / "a.toml").write_text(text)
    (tmp_path / "b.toml").write_text(text)
    case = 'scene = "inclined"\nsize = "small"\n'
    body = {"name and path": f'[[case]]\n{case}material = ["paper", "{MATERIALS_DIR / "paper.toml"}"]\n',
            "two files, one content": f'[[case]]\n{case}material = ["a.toml", "b.toml"]\n',
            "ranks only": f'[[case]]\n{case}np = 1\n[[case]]\n{case}np = 2\n'}[spelling]
    (tmp_path / "c.toml").write_text(f'[campaign]\nname = "twice"\noutput = "out"\n{body}')
    res = subprocess.run([sys.executable, "-m", "dem_cases.cli", "campaign", str(tmp_path / "c.toml"), "--check"],
                         capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert res.returncode == 2, res.stdout + res.stderr
    line = res.stderr.strip().splitlines()
    assert len(line) == 1 and "is the case" in line[0] and "give it once" in line[0], res.stderr
    assert not (tmp_path / "out").exists()
