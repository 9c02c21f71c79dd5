"""The integrator's stability limit with a dashpot, pinned by hand and against one-contact LIGGGHTS runs.

Velocity Verlet with the dashpot evaluated at the half-step velocity (LIGGGHTS 3.8) is stable for
omega h <= 2 (sqrt(1 + zeta^2) - zeta) (derivation: ``dem_cases/timestep.py``). One sphere rests
on a plane under a strong gravity (the contact never opens while stable) and is nudged; stepped
2 % below the limit its motion decays, 2 % above it grows by orders of magnitude. The expected
limits are computed here from the sphere's numbers, not by the code under test.
"""
from __future__ import annotations

import math
import shutil
import subprocess

import pytest

from continuum.material import Contact, Material, Particles
from dem_cases.errors import DemInputError
from dem_cases.timestep import check_timestep, contact_channels, timestep_limits, verlet_limit
from tests.dem_cases.conftest import needs_liggghts

D, RHO = 0.002, 2500.0
M = RHO * math.pi * D**3 / 6.0  # 1.0471976e-05 kg; against a plane m* = m
G = 1000.0  # m/s^2: static overlap m g / k_n = 5.2e-6 m, far above the nudge's 1e-8 m


def hand_limit(omega, zeta):
    """omega h = 2 (sqrt(1 + zeta^2) - zeta), by hand."""
    return 2.0 * (math.sqrt(1.0 + zeta * zeta) - zeta) / omega


def test_limit_formula_by_hand():
    # undamped: omega h = 2; k = 2000 N/m, m = 1e-5 kg -> omega = 14142.1356 rad/s
    assert verlet_limit(2000.0, 0.0, 1e-5) == pytest.approx(2.0 / 14142.135623730950, rel=1e-12)
    # zeta = 0.75: 2 (1.25 - 0.75) = 1.0 -> h = 1/omega = 7.0710678e-5 s
    gamma = 2 * 0.75 * math.sqrt(2000.0 * 1e-5)
    assert verlet_limit(2000.0, gamma, 1e-5) == pytest.approx(7.0710678118654752e-5, rel=1e-12)
    # a pure dashpot: h = 2 m / gamma
    assert verlet_limit(0.0, 0.5, 1e-5) == pytest.approx(4e-5, rel=1e-12)
    # Z contacts: omega^2 and gamma/2m both Z times; zeta = 0.75 and Z = 4 -> omega' = 2 omega, zeta' = 1.5:
    # 2 (sqrt(3.25) - 1.5) / (2 x 14142.1356) = 2.1411e-5 s
    assert verlet_limit(2000.0, gamma, 1e-5, 4) == pytest.approx(2 * (math.sqrt(3.25) - 1.5) / 28284.271247461900,
                                                                 rel=1e-12)


def _material(normal="hooke/stiffness", wall=None, rotation=True, tangential="history", polydispersity=0.0, **contact):
    base = dict(normal=normal, tangential=tangential, rotation=rotation, friction=0.5)
    return Material(particles=Particles(diameter=D, density=RHO, packing_fraction=0.6, polydispersity=polydispersity),
                    contact=Contact(**base, **contact), wall=Contact(**base, **{**contact, **(wall or {})}))


def test_channels_of_a_material_whose_wall_and_pair_differ():
    """Every channel by hand: pair m* = m/2, wall m* = m; tangential mass 2 m*/7 with rotation."""
    mat = _material(kn=2000.0, kt=600.0, gamman=4000.0, gammat=2000.0,
                    wall=dict(kn=2000.0, kt=2000.0, gamman=100000.0, gammat=6000.0))
    ch = {c["name"]: c for c in contact_channels(mat, 1.0)}
    ms, mw = M / 2.0, M
    expect = {  # (k, gamma, m_eff)
        "particle normal": (2000.0, 4000.0 * ms, ms),
        "particle tangential": (600.0, 2000.0 * ms, 2.0 / 7.0 * ms),
        "wall normal": (2000.0, 100000.0 * mw, mw),
        "wall tangential": (2000.0, 6000.0 * mw, 2.0 / 7.0 * mw),
    }
    for name, (k, gamma, m) in expect.items():
        w2, b = 4 * k / m, 4 * gamma / (2 * m)  # Z = 4 contacts
        assert ch[name]["limit_s"] == pytest.approx(2.0 / (math.sqrt(w2 + b * b) + b), rel=1e-12), name
        assert ch[name]["limit_one_contact_s"] == pytest.approx(
            hand_limit(math.sqrt(k / m), gamma / (2 * math.sqrt(k * m))), rel=1e-12), name
    # the strongly damped wall sets it here: Z omega^2 = 4 x 2000 N/m / m = 7.63944e8 1/s^2,
    # Z b = 4 x 50000 1/s = 2e5 1/s -> h = 2 / (2.01904e5 + 2e5) = 4.97631e-6 s
    lim = timestep_limits(mat, 1.0)
    assert lim["stability_channel"] == "wall normal"
    assert lim["stability_time_s"] == pytest.approx(4.97631e-6, rel=1e-5)
    # ... below collision_time/20 = pi sqrt(m*/k_n)/20 = 8.04e-6 s, which knows no dashpot
    assert lim["collision_limit_s"] == pytest.approx(math.pi * math.sqrt(ms / 2000.0) / 20, rel=1e-12)
    # without the wall's dashpot the pair's tangential channel (no wall override) sets it
    soft_wall = _material(kn=2000.0, kt=600.0, gamman=4000.0, gammat=20000.0, wall=dict(gamman=0.0, gammat=0.0))
    assert timestep_limits(soft_wall, 1.0)["stability_channel"] == "particle tangential"


def test_hertz_channel_stiffens_with_the_overlap():
    """Hertz: k = 3/2 k_n(delta) = 2 Y* sqrt(R* delta), at the larger of the impact and static overlaps."""
    mat = _material(normal="hertz", youngs_modulus=5e6, poisson_ratio=0.45, restitution=0.5, tangential="no_history")
    ystar = 5e6 / (2 * (1 - 0.45**2))  # 3.1348e6 Pa
    r_eff, ms = D / 4.0, M / 2.0
    # impact overlap at 1 m/s: (15 m* v^2 / (16 Y* sqrt(R*)))^(2/5)
    d_imp = (15 * ms / (16 * ystar * math.sqrt(r_eff))) ** 0.4
    ch = {c["name"]: c for c in contact_channels(mat, 1.0)}
    assert ch["particle normal"]["overlap_m"] == pytest.approx(d_imp, rel=1e-12)
    assert ch["particle normal"]["stiffness_N_m"] == pytest.approx(2 * ystar * math.sqrt(r_eff * d_imp), rel=1e-12)
    big = {c["name"]: c for c in contact_channels(mat, 1.0, overlap=2e-4)}
    assert big["particle normal"]["overlap_m"] == 2e-4
    # k and gamma both grow as delta^(1/4) relative to sqrt(k): the limit shrinks as delta^(-1/4)
    ratio = ch["particle normal"]["limit_s"] / big["particle normal"]["limit_s"]
    assert ratio == pytest.approx((2e-4 / d_imp) ** 0.25, rel=1e-12)
    assert big["particle tangential"]["stiffness_N_m"] == 0.0  # no_history: a pure dashpot


def test_guard_refuses_above_the_stability_limit_and_names_the_channel():
    mat = _material(kn=2000.0, kt=600.0, gamman=4000.0, gammat=2000.0,
                    wall=dict(kn=2000.0, kt=2000.0, gamman=100000.0, gammat=6000.0))
    assert check_timestep(mat, 4.9e-6, 1.0)["passed"]
    with pytest.raises(DemInputError, match=r"limit for stability = 4\.98e-06 s .*wall normal channel.*ratio 1\.09"):
        check_timestep(mat, 5.4e-6, 1.0)
    # a preparation with other dashpots is checked too, and named
    prep = _material(kn=2000.0, kt=600.0, gamman=4000.0, gammat=2000.0,
                     wall=dict(kn=2000.0, kt=2000.0, gamman=300000.0, gammat=6000.0))
    with pytest.raises(DemInputError, match=r"preparation: stability limit"):
        check_timestep(mat, 4.9e-6, 1.0, preparation=(prep, 4.9e-6))


# ---------------------------------------------------------------------------------------- LIGGGHTS
def _sphere_on_plane(tmp_path, dt, steps, kn, gamman, kt=0.0, gammat=0.0, tangential=False, v=(0.0, 0.0, 1e-4)):
    """Kinetic energies (J) of a sphere on a plane nudged with velocity ``v``: at the start, the end and
    the largest on the way (a blown-up sphere may leave the box: LIGGGHTS then reports 0)."""
    model = "model hooke/stiffness" + (" tangential history" if tangential else "")
    props = {"kn": kn, "kt": kt, "gamman": gamman, "gammat": gammat}
    lines = ["atom_style granular", "atom_modify map array", "boundary f f f", "newton off",
             "communicate single vel yes", "units si",
             "region box block -0.01 0.01 -0.01 0.01 -0.005 0.01 units box", "create_box 2 box",
             "neighbor 0.0005 bin", "neigh_modify delay 0", f"pair_style gran {model}", "pair_coeff * *"]
    lines += [f"fix p_{k} all property/global {k} peratomtypepair 2 {val!r} {val!r} {val!r} {val!r}"
              for k, val in props.items()]
    lines += ["fix p_mu all property/global coefficientFriction peratomtypepair 2 1e6 1e6 1e6 1e6",
              f"fix wall all wall/gran {model} primitive type 2 zplane 0.0",
              f"timestep {dt!r}",
              f"create_atoms 1 single 0 0 {0.5 * D - M * G / kn!r} units box",  # at the static overlap
              f"set atom * diameter {D!r} density {RHO!r}",
              f"velocity all set {v[0]!r} {v[1]!r} {v[2]!r} units box",
              f"fix grav all gravity {G!r} vector 0 0 -1", "fix integr all nve/sphere",
              "thermo_style custom step ke", "thermo_modify norm no lost ignore format float %.10g",
              f"thermo {steps // 100}",
              f"run {steps}"]
    (tmp_path / "in.one").write_text("\n".join(lines) + "\n")
    proc = subprocess.run([shutil.which("liggghts"), "-in", "in.one", "-log", "log.one", "-echo", "none"],
                          cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0 and "ERROR" not in proc.stdout, proc.stdout[-2000:]
    rows = [ln.split() for ln in proc.stdout.splitlines()]
    rows = [r for r in rows if len(r) == 2 and r[0].isdigit()]
    ke = [float(r[1]) for r in rows]
    return ke[0], ke[-1], max(ke)


@pytest.mark.liggghts
@needs_liggghts
@pytest.mark.parametrize("zeta", [0.0, 0.5, 2.0])
def test_normal_channel_against_liggghts(tmp_path, zeta):
    kn = 2000.0
    omega = math.sqrt(kn / M)  # 13819.77 rad/s
    gamman = 2.0 * zeta * omega  # 1/s: gamma = gamman m* = 2 zeta sqrt(k m)
    h = hand_limit(omega, zeta)  # zeta 0: 1.4472e-4 s; 0.5: 8.944e-5 s; 2: 3.416e-5 s
    assert verlet_limit(kn, gamman * M, M) == pytest.approx(h, rel=1e-12)
    ke0, end, most = _sphere_on_plane(tmp_path, 0.98 * h, 1000, kn, gamman)
    assert most <= 1.0001 * ke0 and end <= ke0
    _, _, above = _sphere_on_plane(tmp_path, 1.02 * h, 1000, kn, gamman)
    assert above > 1e3 * ke0


@pytest.mark.liggghts
@needs_liggghts
def test_rotating_tangential_channel_against_liggghts(tmp_path):
    """Tangential history spring with rotation, overdamped (zeta_t = 1.5): m_eff = 2 m/7 on a plane."""
    kn, gamman = 2000.0, 0.4 * math.sqrt(2000.0 / M)  # normal zeta 0.2: its limit 1.186e-4 s is far above
    kt = 200.0
    m_t = 2.0 * M / 7.0
    omega_t = math.sqrt(kt / m_t)  # 8175.8 rad/s
    gammat = 2.0 * 1.5 * math.sqrt(kt * m_t) / M  # 1/s, multiplied by m* = m
    h = hand_limit(omega_t, 1.5)  # 0.60555 / omega_t = 7.4066e-5 s
    ke0, end, most = _sphere_on_plane(tmp_path, 0.98 * h, 2000, kn, gamman, kt, gammat, True, v=(1e-4, 0.0, 0.0))
    assert most <= 1.0001 * ke0 and end <= ke0
    _, _, above = _sphere_on_plane(tmp_path, 1.02 * h, 2000, kn, gamman, kt, gammat, True, v=(1e-4, 0.0, 0.0))
    assert above > 1e3 * ke0
