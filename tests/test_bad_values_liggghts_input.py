"""Every value written into a LIGGGHTS input is a typed value rendered from what was parsed.

A newline in ``--set modes=$'1,\\n2'`` used to pass validation (``int`` strips whitespace) and reach
the input verbatim, where LIGGGHTS read the second line as a command. The scene parameters are now
one printable line, the mode list is parsed strictly and written from the parsed integers, and the
renderer refuses any template value that is not a finite number, an integer or a plain word.
"""
import dataclasses
import math

import numpy as np
import pytest

from dem_cases.errors import DemInputError
from dem_cases.scenes import SCENES, get_scene
from dem_cases.scenes.base import MAX_RUN_STEPS, check_template_value


@pytest.mark.parametrize("modes", ["1,\n2", "1,2\n", "1,2\r", "1\t,2", "1,2;run 1", "1,2 # x", "1,$x", "1,2&", "1,,2",
                                   "1,2,", "", "1.0,2", "+1,2", "1e0,2", "１,2"])
def test_bad_mode_lists_refused(modes):
    with pytest.raises(DemInputError, match=r"^modes = "):
        get_scene("shear_wave").make_params({"modes": modes})


def test_modes_written_from_the_parsed_integers(tmp_path):
    scene = get_scene("shear_wave")
    p, m = scene.make_params({"modes": " 1 , 2"})
    text = scene.render(scene.prepare(p, m, tmp_path))
    assert p.mode_list == [1, 2]
    assert "modes 1,2, k_m" in text and " 1 , 2" not in text
    # the per-mode variables exist for exactly the parsed modes
    assert [line.split()[1] for line in text.splitlines() if line.startswith("variable s")] == ["s1", "s2"]


@pytest.mark.parametrize("value", ["a\nb", "x # comment", "${v}", "a & b", "'q'", '"q"', "caf\u00e9"])
def test_renderer_refuses_text_that_is_not_a_plain_word(value):
    with pytest.raises(DemInputError, match="cannot be written into the LIGGGHTS input"):
        check_template_value("wall", value)


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf, np.float64("nan"), [1.0, math.nan]])
def test_renderer_refuses_non_finite_numbers(value):
    with pytest.raises(DemInputError, match="must be finite to be written into the LIGGGHTS input"):
        check_template_value("timestep", value)


def test_renderer_accepts_typed_values_and_our_own_command_blocks():
    for key, value in [("timestep", 1e-5), ("steps", np.int64(7)), ("modes", [1, 2]), ("boundary", "f f p"),
                       ("mesh_file", "tube.stl"), ("contact", "pair_style gran model hooke\npair_coeff * *")]:
        check_template_value(key, value)
    with pytest.raises(DemInputError, match="not a boolean"):
        check_template_value("flag", True)


@pytest.mark.parametrize("name", sorted(SCENES))
def test_every_scene_renders_typed_values_only(name, tmp_path):
    """The small size of each scene passes the renderer's check, and no user string but the parsed
    choices appears in its input."""
    scene = get_scene(name)
    p, m = scene.make_params({}, "small")
    prepared = scene.prepare(p, m, tmp_path)
    for key, value in prepared.context.items():
        check_template_value(key, value)
    text = scene.render(prepared)
    assert "\r" not in text and "$" not in text
    for f in dataclasses.fields(p):
        value = getattr(p, f.name)
        if isinstance(value, str) and f.name not in ("material", "modes"):
            assert f.metadata.get("choices"), f"free text parameter {f.name} would reach the input"


def test_string_parameters_are_one_printable_line():
    with pytest.raises(DemInputError, match=r"polarization = 'transverse\\n': must be one line of printable text"):
        get_scene("shear_wave").make_params({"polarization": "transverse\n"})
    with pytest.raises(DemInputError, match=r"material = 'paper\\x00': must be one line of printable text"):
        get_scene("tube").make_params({"material": "paper\x00"})


def test_stage_longer_than_one_liggghts_run_refused():
    scene = get_scene("tube")
    p, _ = scene.make_params({"timestep": "1e-6"})
    duration = (MAX_RUN_STEPS + 1) * 1e-6
    with pytest.raises(DemInputError, match=rf"duration = {duration!r} s at timestep = 1e-06 s is 2.15e\+09 steps"):
        scene.make_params({"timestep": "1e-6", "duration": repr(duration)})
    assert p.timestep == 1e-6
