"""What LIGGGHTS says when it stops, and a container mesh it accepts at every documented size.

LIGGGHTS' ``error->one()`` prints its ERROR line and calls MPI_Abort, which does not flush stdio; read
through a pipe the one line that says why was lost, and the user saw only Open MPI's MPI_ABORT text.
The vibrating bed's container made such an error for tall or wide containers (a sliver triangle).
"""
import math
import subprocess
import sys

import numpy as np
import pytest

from dem_cases.errors import DemRunError
from dem_cases.runner import run_liggghts
from dem_cases.scenes import vibrating_bed as vb

# One triangle of legs 1 mm and 1 m: its smallest angle, atan(1e-3) = 0.057 deg, is below what
# LIGGGHTS' mesh check accepts, and the check ends the run through error->one().
SLIVER_STL = """solid s
 facet normal 1 0 0
  outer loop
   vertex 0 0 0
   vertex 0 0.001 0
   vertex 0 0.001 1
  endloop
 endfacet
endsolid s
"""

SLIVER_INPUT = """atom_style granular
atom_modify map array sort 0 0
boundary f f f
newton off
communicate single vel yes
units si
region reg block -0.01 0.01 -0.01 0.01 -0.01 1.01 units box
create_box 1 reg
neighbor 0.001 bin
fix m all property/global youngsModulus peratomtype 5e6
fix p all property/global poissonsRatio peratomtype 0.45
fix r all property/global coefficientRestitution peratomtypepair 1 0.5
fix f all property/global coefficientFriction peratomtypepair 1 0.5
pair_style gran model hertz tangential history
pair_coeff * *
timestep 1e-6
fix wall all mesh/surface file sliver.stl type 1
run 1
"""


def test_an_error_of_one_rank_reaches_the_message(tmp_path):
    (tmp_path / "sliver.stl").write_text(SLIVER_STL)
    (tmp_path / "in.test").write_text(SLIVER_INPUT)
    with pytest.raises(DemRunError) as err:
        run_liggghts(tmp_path, "in.test", progress=False)
    assert str(err.value).startswith("LIGGGHTS failed: ERROR: Mesh wall: The minumum angle of mesh element 0")


def _smallest_angle_deg(tri) -> float:
    angles = []
    for i in range(3):
        u, v = tri[(i + 1) % 3] - tri[i], tri[(i + 2) % 3] - tri[i]
        angles.append(math.degrees(math.acos(u @ v / np.linalg.norm(u) / np.linalg.norm(v))))
    return min(angles)


def _area(tri) -> float:
    return 0.5 * float(np.linalg.norm(np.cross(tri[1] - tri[0], tri[2] - tri[0])))


@pytest.mark.parametrize("half_width, half_depth, height", [(0.015, 0.0031, 0.02), (0.1, 0.0031, 0.1)])
def test_shipped_containers_keep_two_triangles_a_face(half_width, half_depth, height):
    x0, x1, y0, y1, h = -half_width, half_width, -half_depth, half_depth, height
    expected = [((x0, y0, 0), (x1, y0, 0), (x1, y1, 0)), ((x0, y0, 0), (x1, y1, 0), (x0, y1, 0)),
                ((x0, y0, 0), (x0, y1, 0), (x0, y1, h)), ((x0, y0, 0), (x0, y1, h), (x0, y0, h)),
                ((x1, y0, 0), (x1, y0, h), (x1, y1, h)), ((x1, y0, 0), (x1, y1, h), (x1, y1, 0))]
    assert np.array_equal(vb.container_triangles(half_width, half_depth, height), np.asarray(expected, float))


@pytest.mark.parametrize("half_width, height", [(0.015, 21.0), (500.0, 0.02)])
def test_a_tall_or_wide_container_is_cut_into_panels_LIGGGHTS_accepts(half_width, height):
    half_depth = 0.0031
    tris = vb.container_triangles(half_width, half_depth, height)
    # no sliver: legs at most 50:1, i.e. the smallest angle at least atan(1/50) = 1.146 deg
    assert min(_smallest_angle_deg(t) for t in tris) >= math.degrees(math.atan(1 / 50)) - 1e-9
    # the panels tile the faces: bottom 2w x 2d, two walls 2d x h
    assert sum(_area(t) for t in tris) == pytest.approx(2 * half_width * 2 * half_depth + 2 * 2 * half_depth * height,
                                                        rel=1e-12)
    # every normal points as the face's did (into the container): bottom +z, left wall +x, right -x
    normals = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    bottom = np.all(tris[:, :, 2] == 0, axis=1)
    left, right = np.all(tris[:, :, 0] == -half_width, axis=1), np.all(tris[:, :, 0] == half_width, axis=1)
    assert np.all(normals[bottom, 2] > 0) and np.all(normals[left, 0] > 0) and np.all(normals[right, 0] < 0)
    assert bottom.sum() + left.sum() + right.sum() == len(tris)


def test_a_thousand_layers_bed_runs(tmp_path):
    """layers = 1000 (a 2 m container) made LIGGGHTS refuse its sliver mesh; a few steps now run."""
    proc = subprocess.run([sys.executable, "-m", "dem_cases.cli", "dem", "vibrating_bed", "--size", "small",
                           "--set", "layers=1000", "--set", "settle_time=0.0001", "--set", "duration=0.0001",
                           "--out", str(tmp_path / "bed"), "--no-progress"], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "9 frames, 14000 atoms" in proc.stdout
