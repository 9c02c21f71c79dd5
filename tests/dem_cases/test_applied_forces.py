"""The contact forces the store holds are the ones LIGGGHTS applied (dem_cases.applied_forces).

Two spheres collide obliquely and spinning, alone in a box: the force LIGGGHTS applied to sphere 1
(its ``f`` in the per-atom dump) is then exactly the contact force on it, an expected value the
rebuilt forces are held to at every frame, for each tangential model: Hertz-Mindlin and
Hooke/history with a tangential dashpot (sticking and sliding frames), a viscous tangential force
without spring (no_history) and none (off). The dump's own re-evaluation is shown to miss it.
"""
from __future__ import annotations

import subprocess

import numpy as np
import pytest

from continuum.material import load_material
from dem_cases import dumps
from dem_cases import store
from dem_cases.applied_forces import AppliedForces, AtomFrame, applied_pair_forces
from dem_cases.errors import DemRunError
from dem_cases.liggghts_input import contact_lines, integrator
from dem_cases.scenes.base import CONTACT_NCOLS, contact_keywords
from tests.dem_cases.conftest import needs_liggghts

pytestmark = [pytest.mark.liggghts, needs_liggghts]

DT = 2e-7  # s, ~t_c / 6000
PARTICLES = '[particles]\ndiameter = 0.002\ndensity = 2500.0\npacking_fraction = 0.6\npolydispersity = 0.0\n'
LAWS = {
    "hertz_history": 'normal = "hertz"\ntangential = "history"\nrotation = true\nfriction = 0.5\n'
                     'youngs_modulus = 5.0e6\npoisson_ratio = 0.45\nrestitution = 0.5\n',
    "hooke_history": 'normal = "hooke/stiffness"\ntangential = "history"\nrotation = true\nfriction = 0.3\n'
                     'kn = 2000.0\nkt = 571.4\ngamman = 5000.0\ngammat = 3000.0\n',
    "no_history": 'normal = "hooke/stiffness"\ntangential = "no_history"\nrotation = true\nfriction = 0.3\n'
                  'kn = 2000.0\nkt = 571.4\ngamman = 5000.0\ngammat = 20000.0\n',
    "off": 'normal = "hertz"\ntangential = "off"\nrotation = false\n'
           'youngs_modulus = 5.0e6\npoisson_ratio = 0.45\nrestitution = 0.3\n',
}


def _collide(tmp_path, name, extra=""):
    mat_file = tmp_path / f"{name}.toml"
    mat_file.write_text(PARTICLES + "[contact]\n" + LAWS[name])
    material = load_material(mat_file)
    keywords, n_history = contact_keywords(material)
    ncols = CONTACT_NCOLS + n_history
    rot = material.contact.rotation
    cols = "id type x y z vx vy vz fx fy fz radius mass" + (" omegax omegay omegaz tqx tqy tqz" if rot else "")
    fmt = " ".join(["%d", "%d"] + ["%.17g"] * (len(cols.split()) - 2))
    (tmp_path / "in.two").write_text(f"""atom_style granular
atom_modify map array
boundary f f f
newton off
communicate single vel yes
units si
region box block -0.01 0.01 -0.01 0.01 -0.01 0.01 units box
create_box 1 box
neighbor 0.0005 bin
neigh_modify delay 0
{contact_lines(material, ("particle",))}
timestep {DT}
create_atoms 1 single 0.0 0.0 0.0 units box
create_atoms 1 single 0.00199 0.0 0.0 units box
set atom * diameter 0.002 density 2500
group a id 1
group b id 2
velocity a set 0.05 0.3 0.0
velocity b set -0.05 -0.2 0.1
{integrator(material)}
{extra}
compute cpl all pair/gran/local {' '.join(keywords)}
dump d all custom 4 traj.dump {cols}
dump_modify d sort id format "{fmt}"
dump dl all local 4 contacts.dump {' '.join(f'c_cpl[{k}]' for k in range(1, ncols + 1))}
dump_modify dl format "{' '.join(['%.17g'] * ncols)}"
run 3000
""")
    subprocess.run(["liggghts", "-in", "in.two", "-log", "log.two", "-echo", "none"], cwd=tmp_path, check=True,
                   capture_output=True, timeout=120)
    layout = dumps.pair_gran_local_layout(keywords, n_history)
    contacts = {f.step: f for f in dumps.iter_dump(tmp_path / "contacts.dump")}
    rows = []
    for raw in dumps.iter_dump(tmp_path / "traj.dump"):
        f = dumps.atoms_sorted(raw)
        block = contacts.get(f.step)
        if block is None or len(block) == 0:
            continue
        cf = dumps.contact_fields(block, layout)
        atoms = AtomFrame(f.column("id").astype(np.int64), f.column("type").astype(np.int64),
                          f.columns_of("x", "y", "z"), f.columns_of("vx", "vy", "vz"),
                          f.columns_of("omegax", "omegay", "omegaz") if rot else None,
                          f.columns_of("fx", "fy", "fz"), f.columns_of("tqx", "tqy", "tqz") if rot else None,
                          f.column("radius"), f.column("mass"), np.ones(len(f), bool))
        out = applied_pair_forces(atoms, cf, material, DT, f.step, np.ones(3), np.zeros(3, bool))
        on_1 = np.where(cf["id_i"][0] == 1, 1.0, -1.0)  # the dump's i may be either sphere
        rows.append(dict(applied=atoms.f[0], rebuilt=on_1 * out["force"][0], dumped=on_1 * cf["force"][0],
                         capped=bool(out["capped"][0]), fn=np.linalg.norm(out["force_normal"][0]),
                         ft=np.linalg.norm(out["force_tangential"][0])))
    return material, rows


def _forces(material):
    return AppliedForces(material, DT, np.full(3, 0.02), np.zeros(3, bool))


@pytest.mark.parametrize("name", list(LAWS))
def test_rebuilt_contact_force_is_the_applied_force_at_every_frame(tmp_path, name):
    material, rows = _collide(tmp_path, name)
    assert len(rows) > 100  # the contact lasts ~1200 steps, dumped every 4
    applied = np.array([r["applied"] for r in rows])
    rebuilt = np.array([r["rebuilt"] for r in rows])
    dumped = np.array([r["dumped"] for r in rows])
    scale = np.linalg.norm(applied, axis=1)
    err = np.linalg.norm(rebuilt - applied, axis=1) / scale
    assert err.max() < 1e-6, f"worst frame {err.argmax()} of {len(rows)}: {err.max():.3g}"
    # the dump's re-evaluation (end-of-step velocities, spring branch re-tested) is not what acted
    assert (np.linalg.norm(dumped - applied, axis=1) / scale).max() > 1e-5
    capped = np.array([r["capped"] for r in rows])
    if material.contact.tangential == "history":
        assert 0 < capped.sum() < len(rows), "the collision should stick and slide"
        ratio = np.array([r["ft"] / (material.contact.friction * r["fn"]) for r in rows])
        np.testing.assert_allclose(ratio[capped], 1.0, rtol=1e-9)
    elif material.contact.tangential == "off":
        assert np.all(np.array([r["ft"] for r in rows]) == 0.0)


def _store(tmp_path, material):
    return store.write_store(tmp_path / "run.h5", scene="x", attrs={}, box_lo=[-0.01] * 3, box_hi=[0.01] * 3,
                             periodic=[False] * 3, timestep=DT, atoms_dump=tmp_path / "traj.dump",
                             contacts_dump=tmp_path / "contacts.dump", wall_dump=None,
                             friction=dict(particle=material.contact.friction, wall=0.0, wall_types=[]),
                             forces=_forces(material))


def test_the_store_holds_the_applied_force_and_its_balance(tmp_path):
    material, rows = _collide(tmp_path, "hertz_history")
    summary = _store(tmp_path, material)
    balance = summary["applied_forces"]["balance"]
    assert balance["imbalance"] < 1e-12 and balance["atom_frames"] == 2 * 751
    with store.RunStore(tmp_path / "run.h5") as rs:
        stored = np.concatenate([rs.contacts(k)["force"] for k in range(rs.n_frames)])
        assert rs.h5["contacts"].attrs["force_source"].startswith("applied")
    on_1 = np.array([r["rebuilt"] for r in rows])
    np.testing.assert_allclose(np.abs(stored), np.abs(on_1), rtol=0, atol=1e-12 * np.abs(on_1).max())
    # how far the dump's re-evaluation was from what acted, recorded beside
    dumped = summary["applied_forces"]["dumped_reevaluation"]
    assert dumped["n"] == len(rows) and dumped["max_relative_difference"] > 1e-5


def test_a_force_the_store_does_not_hold_fails_the_run_and_writes_no_store(tmp_path):
    """A drag LIGGGHTS applies that is neither a contact, a wall nor gravity: the balance sees it."""
    material, _ = _collide(tmp_path, "hertz_history", extra="fix drag all viscous 1.0e-5")
    with pytest.raises(DemRunError, match=r"^force balance: particle [12] at step \d+: .*\(tolerance 1e-09\)") as exc:
        _store(tmp_path, material)
    assert "\n" not in str(exc.value)
    assert not (tmp_path / "run.h5").exists() and not list(tmp_path.glob("*.partial"))
