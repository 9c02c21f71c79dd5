"""The force-law mapping pinned against a two-particle LIGGGHTS run (compute pair/gran/local at step 0).

Two spheres at a given overlap and relative velocity; LIGGGHTS' force on i, its normal and its
tangential part are read back at full precision and compared with ``continuum.forcelaw.pair_force``.
"""
import shutil
import subprocess

import numpy as np
import pytest

from continuum.forcelaw import Pair, pair_force
from continuum.material import Contact, Particles

pytestmark = pytest.mark.liggghts

PROPERTIES = {
    "youngs_modulus": ("youngsModulus", "peratomtype"),
    "poisson_ratio": ("poissonsRatio", "peratomtype"),
    "restitution": ("coefficientRestitution", "peratomtypepair 1"),
    "friction": ("coefficientFriction", "peratomtypepair 1"),
    "characteristic_velocity": ("characteristicVelocity", "scalar"),
    "kn": ("kn", "peratomtypepair 1"),
    "kt": ("kt", "peratomtypepair 1"),
    "gamman": ("gamman", "peratomtypepair 1"),
    "gammat": ("gammat", "peratomtypepair 1"),
}
N_COLUMNS = 25  # pos(6) vel(6) id(3) force(3) force_normal(3) force_tangential(3) delta(1)


def two_particle_forces(tmp_path, contact: Contact, diameter, density, overlap, v1, v2=(0.0, 0.0, 0.0)):
    """Run LIGGGHTS on two spheres along x; return (row dict) for the single contact."""
    lines = ["atom_style granular", "atom_modify map array", "boundary f f f", "newton off",
             "communicate single vel yes", "units si",
             "region box block -0.01 0.01 -0.01 0.01 -0.01 0.01 units box", "create_box 1 box",
             "neighbor 0.001 bin", "neigh_modify delay 0"]
    for key, (name, kind) in PROPERTIES.items():
        value = getattr(contact, key)
        if value is not None:
            lines.append(f"fix p_{name} all property/global {name} {kind} {value!r}")
    lines.append(f"pair_style gran model {contact.normal} tangential {contact.tangential}")
    lines += ["pair_coeff * *", "timestep 1e-8",
              "create_atoms 1 single 0 0 0 units box",
              f"create_atoms 1 single {diameter - overlap!r} 0 0 units box",
              f"set atom * diameter {diameter!r} density {density!r}",
              "group a id 1", "group b id 2",
              f"velocity a set {v1[0]!r} {v1[1]!r} {v1[2]!r} units box",
              f"velocity b set {v2[0]!r} {v2[1]!r} {v2[2]!r} units box",
              "fix integr all nve/sphere",
              "compute cpl all pair/gran/local pos vel id force force_normal force_tangential delta",
              "dump dl all local 1 contacts.dump " + " ".join(f"c_cpl[{k}]" for k in range(1, N_COLUMNS + 1)),
              'dump_modify dl format "' + " ".join(["%.17g"] * N_COLUMNS) + '"',
              "run 0"]
    (tmp_path / "in.two").write_text("\n".join(lines) + "\n")
    proc = subprocess.run([shutil.which("liggghts"), "-in", "in.two", "-log", "log.two", "-echo", "none"],
                          cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0 and "ERROR" not in proc.stdout, proc.stdout[-2000:]
    text = (tmp_path / "contacts.dump").read_text().splitlines()
    row = np.array(text[text.index(next(t for t in text if t.startswith("ITEM: ENTRIES"))) + 1].split(), float)
    return {"id": row[12:14].astype(int), "force": row[15:18], "force_normal": row[18:21],
            "force_tangential": row[21:24], "delta": row[24]}


def predicted(contact, particles, overlap, v1, v2, diameter):
    """Force on particle 1 from 2 (2 sits at +x): our formulas."""
    r, m = 0.5 * diameter, particles.density * np.pi * diameter**3 / 6.0
    e_n = np.array([-1.0, 0.0, 0.0])  # (x_1 - x_2)/|x_1 - x_2|
    dv = np.asarray(v1) - np.asarray(v2)
    vn = dv @ e_n
    vt = dv - vn * e_n
    fn, ft = pair_force(contact, Pair(r, m, r, m), overlap, vn, vt)
    return fn * e_n, ft


CASES = {
    "hertz, cap inactive": Contact(normal="hertz", tangential="no_history", friction=100.0,
                                   youngs_modulus=5e6, poisson_ratio=0.45, restitution=0.5),
    "hertz/stiffness, cap inactive": Contact(normal="hertz/stiffness", tangential="no_history", friction=100.0,
                                             kn=3.0e6, kt=1.0e6, gamman=2.0e4, gammat=5.0e3),
    "hooke/stiffness, cap inactive": Contact(normal="hooke/stiffness", tangential="no_history", friction=1e6,
                                             kn=2000.0, kt=571.4, gamman=5000.0, gammat=1000.0),
    "hooke/stiffness, Coulomb cap acts": Contact(normal="hooke/stiffness", tangential="no_history", friction=0.05,
                                                 kn=2000.0, kt=571.4, gamman=5000.0, gammat=1000.0),
    "hooke, tangential off": Contact(normal="hooke", tangential="off", youngs_modulus=5e6, poisson_ratio=0.3,
                                     restitution=0.7, characteristic_velocity=0.5),
}


@pytest.mark.parametrize("name", list(CASES))
def test_pair_force_matches_liggghts(tmp_path, name):
    contact = CASES[name]
    diameter, density, overlap = 0.002, 2500.0, 2.0e-5
    v1, v2 = (0.1, 0.3, -0.2), (-0.05, 0.0, 0.1)
    got = two_particle_forces(tmp_path, contact, diameter, density, overlap, v1, v2)
    assert list(got["id"]) == [1, 2]
    assert got["delta"] == pytest.approx(overlap, rel=1e-9)
    fn, ft = predicted(contact, Particles(diameter, density, 0.6), got["delta"], v1, v2, diameter)
    np.testing.assert_allclose(got["force_normal"], fn, rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(got["force_tangential"], ft, rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(got["force"], fn + ft, rtol=1e-9, atol=1e-15)
    if "cap acts" in name:
        assert np.linalg.norm(ft) == pytest.approx(contact.friction * np.linalg.norm(fn), rel=1e-9)
    if contact.tangential == "off":
        assert np.all(got["force_tangential"] == 0)
