"""`dcw dem --list` shows the defaults a run without --set gets (no LIGGGHTS)."""
import json

from dem_cases import cli


def test_listed_defaults_are_the_default_materials(capsys):
    """inclined's theta_deg follows the material: the listing's size columns give the default material's
    (paper: 14 deg), the per-material line every shipped material's."""
    assert cli.main(["dem", "--list", "--json"]) == 0
    rows = {r["name"]: r for r in json.loads(capsys.readouterr().out)["inclined"]["params"]}
    assert rows["material"]["default"] == "paper"
    assert rows["theta_deg"]["size_defaults"] == {"small": 14.0, "demo": 14.0, "paper": 14.0}
    assert rows["theta_deg"]["material_defaults"]["glass"] == 22.0
    assert cli.main(["dem", "--list"]) == 0
    text = capsys.readouterr().out
    line = next(line for line in text.splitlines() if line.strip().startswith("theta_deg"))
    assert line.split()[2:5] == ["14.0", "14.0", "14.0"]
    assert "defaults are those of the default material (paper)" in text
