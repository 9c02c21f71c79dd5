"""The dissipated power of the split against a two-particle LIGGGHTS collision's energy loss.

Two equal spheres (the paper-family law: hooke/stiffness, viscous tangential force, translation
only) meet obliquely; LIGGGHTS dumps the contact and both atoms every step. At every step the
kinetic energy plus the energy stored in the contact plus the energy the dashpots have dissipated
so far (the split's power, integrated by the trapezoidal rule) equals the kinetic energy before
the collision, and after it the dissipated energy is the whole loss. Measured at dt = 1e-7 s
(contact 1.6e-4 s): balance within 6.6e-4 of the initial energy, dissipated / loss - 1 = -1.5e-3
(both O(dt / t_contact)); at dt = 5e-8 s as here, half of that.
"""
import shutil
import subprocess

import numpy as np
import pytest

from coarse.stress_split import ContactData, split_forces
from continuum.forcelaw import PairLaw
from continuum.material import Contact
from dem_cases import dumps

D, RHO_S = 0.002, 2500.0
M = RHO_S * np.pi * D**3 / 6
LAW = Contact(normal="hooke/stiffness", tangential="no_history", rotation=False, friction=1e6,
              kn=2000.0, kt=571.4, gamman=5000.0, gammat=1000.0)
DT, STEPS = 5e-8, 8000
V0 = np.array([0.1, 0.04, 0.0])  # m/s, the relative velocity of 1 towards 2 (x: normal, y: tangential)


def _run(tmp_path):
    data = ["LIGGGHTS data", "", "2 atoms", "1 atom types", ""] + [f"-0.01 0.01 {a}lo {a}hi" for a in "xyz"] + [
        "", "Atoms", "", f"1 1 {D!r} {RHO_S!r} 0 0 0", f"2 1 {D!r} {RHO_S!r} {D * 1.00001!r} 0 0", "",
        "Velocities", "", "1 " + " ".join(repr(float(c)) for c in (*(V0 / 2), 0, 0, 0)),
        "2 " + " ".join(repr(float(c)) for c in (*(-V0 / 2), 0, 0, 0)), ""]
    (tmp_path / "two.data").write_text("\n".join(data))
    lines = ["atom_style granular", "atom_modify map array", "boundary f f f", "newton off",
             "communicate single vel yes", "units si", "read_data two.data", "neighbor 0.001 bin",
             "neigh_modify delay 0",
             f"fix p_kn all property/global kn peratomtypepair 1 {LAW.kn!r}",
             f"fix p_kt all property/global kt peratomtypepair 1 {LAW.kt!r}",
             f"fix p_gn all property/global gamman peratomtypepair 1 {LAW.gamman!r}",
             f"fix p_gt all property/global gammat peratomtypepair 1 {LAW.gammat!r}",
             f"fix p_mu all property/global coefficientFriction peratomtypepair 1 {LAW.friction!r}",
             "pair_style gran model hooke/stiffness tangential no_history", "pair_coeff * *",
             f"timestep {DT!r}", "fix integr all nve",
             "compute cpl all pair/gran/local pos vel id force force_normal force_tangential delta",
             "dump dl all local 1 contacts.dump " + " ".join(f"c_cpl[{k}]" for k in range(1, 26)),
             'dump_modify dl format "' + " ".join(["%.17g"] * 25) + '"',
             "dump da all custom 1 atoms.dump id vx vy vz", 'dump_modify da format "%d %.17g %.17g %.17g" sort id',
             f"run {STEPS}"]
    (tmp_path / "in.two").write_text("\n".join(lines) + "\n")
    proc = subprocess.run([shutil.which("liggghts"), "-in", "in.two", "-log", "log.two", "-echo", "none"],
                          cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0 and "ERROR" not in proc.stdout, proc.stdout[-2000:]
    atoms = {f.step: np.column_stack([f.column(c) for c in ("vx", "vy", "vz")]) for f in dumps.iter_dump(tmp_path / "atoms.dump")}
    contacts = {}
    for f in dumps.iter_dump(tmp_path / "contacts.dump"):
        if len(f):
            contacts[f.step] = np.column_stack([f.column(c) for c in f.columns])
    return atoms, contacts


@pytest.mark.liggghts
@pytest.mark.skipif(shutil.which("liggghts") is None, reason="liggghts not installed")
def test_dissipated_energy_is_the_collisions_loss(tmp_path):
    atoms, contacts = _run(tmp_path)
    law = PairLaw(LAW)
    ke = {s: 0.5 * M * float(np.sum(v * v)) for s, v in atoms.items()}
    ke0 = 0.5 * M * 2 * float(np.sum((V0 / 2) ** 2))
    assert ke[0] == pytest.approx(ke0, rel=1e-12)
    steps = sorted(contacts)
    assert len(steps) > 2000 and steps[-1] < STEPS - 100  # the contact lasted and ended
    power, stored = [], []
    for s in steps:
        row = contacts[s][0]
        split = split_forces(law, ContactData(x_i=row[0:3], x_j=row[3:6], v_i=row[6:9], v_j=row[9:12],
                                              delta=[row[24]], r_i=D / 2, r_j=D / 2, m_i=M, m_j=M,
                                              force=row[15:18], force_normal=row[18:21]))
        power.append(split.power_normal_W[0] + split.power_tangential_W[0] + split.power_sliding_W[0])
        stored.append(split.elastic_energy_J[0])
    power, stored = np.array(power), np.array(stored)
    assert np.all(power >= 0)
    dissipated = np.concatenate([[0.0], np.cumsum(0.5 * (power[1:] + power[:-1]) * DT)])
    # energy balance at every step of the contact, to the time-discretisation error O(dt / t_contact)
    balance = np.array([ke[s] for s in steps]) + stored + dissipated
    assert np.abs(balance - ke0).max() < 2e-3 * ke0
    # after the collision: what the dashpots dissipated is the kinetic energy lost
    loss = ke0 - ke[STEPS]
    assert loss > 0.05 * ke0  # a real loss (restitution well below 1)
    assert dissipated[-1] == pytest.approx(loss, rel=2e-3)
