"""The linear-response command refuses a store of another scene, with exit code 2 and one error line."""
from __future__ import annotations

from pathlib import Path

from dem_cases.linear_response_io import main

DATA = Path(__file__).resolve().parents[2] / "dem_cases" / "data" / "cg_reference"


def test_a_store_of_another_scene_is_refused(capsys):
    assert main([str(DATA / "tube_small.run.h5")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "scene 'tube'" in err and err.count("\n") == 1
