"""The bad-input matrix: every `dcw` command, a user's worst day, one clear line and nothing written.

Each case runs the real CLI in a fresh directory holding a few good files; it asserts the exit code
(2 for bad input), that stderr is exactly one line ``error: ...`` naming the offending key or file,
that there is no traceback, and that no file in the directory was created, changed or removed.
"""
import os
import shutil
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent
PAPER = (ROOT / "dem_cases/materials/paper.toml").read_text()

GOOD_DUMP = """ITEM: TIMESTEP
0
ITEM: NUMBER OF ATOMS
2
ITEM: BOX BOUNDS pp pp pp
0 0.01
0 0.01
0 0.01
ITEM: ATOMS id type x y z vx vy vz radius mass
1 1 0.002 0.005 0.005 0 0 0 0.001 1e-5
2 1 0.007 0.005 0.005 0 0 0 0.001 1e-5
"""


REFERENCE_STORE = ROOT / "dem_cases/data/cg_reference/inclined_small.run.h5"
GLASS = (ROOT / "dem_cases/materials/glass.toml").read_text()


def _store_variant(src: Path, dst: Path, change) -> None:
    shutil.copy(src, dst)
    with h5py.File(dst, "r+") as f:
        change(f)


def _set_row(name, frame, row, col, value):
    def change(f):
        data = f[name][frame] if frame is not None else f[name][()]
        data[row, col] = value
        if frame is None:
            f[name][...] = data
        else:
            f[name][frame] = data
    return change


def setup_files(d: Path):
    (d / "paper.toml").write_text(PAPER)
    (d / "bad.toml").write_text("[particles\ndiameter = 1\n")
    (d / "typo.toml").write_text(PAPER.replace("density", "densty", 1))
    (d / "restitution.toml").write_text(
        "[particles]\ndiameter = 0.002\ndensity = 2500.0\npacking_fraction = 0.6\n[contact]\nnormal = \"hertz\"\n"
        "tangential = \"history\"\nfriction = 0.5\nyoungs_modulus = 5e6\npoisson_ratio = 0.45\nrestitution = 1.2\n")
    (d / "dense.toml").write_text(PAPER.replace("packing_fraction = 0.6", "packing_fraction = 0.8"))
    (d / "nan.toml").write_text(PAPER.replace("diameter = 0.002", "diameter = nan"))
    (d / "wrongtype.toml").write_text(PAPER.replace("kn = 2000.0", 'kn = "stiff"'))
    # finite values whose derived numbers leave double precision (volume overflows, mass underflows)
    (d / "huge.toml").write_text(PAPER.replace("diameter = 0.002", "diameter = 1e308"))
    (d / "tiny.toml").write_text(PAPER.replace("diameter = 0.002", "diameter = 1e-300"))
    (d / "limp.toml").write_text(GLASS.replace("youngs_modulus = 5.0e6", "youngs_modulus = 1e-300"))
    (d / "damped.toml").write_text(PAPER.replace("gamman = 5000.0", "gamman = 1e308"))
    (d / "heavy.toml").write_text(PAPER.replace("density = 2500.0", "density = 1e300"))
    # files that are no material: a FIFO (would block), a directory, binary bytes, 2 MB of zeros
    os.mkfifo(d / "pipe.toml")
    (d / "folder.toml").mkdir()
    (d / "binary.toml").write_bytes(bytes(range(128, 256)) * 4)
    with open(d / "large.toml", "wb") as f:
        f.truncate(2 << 20)
    (d / "table.csv").write_text("not a contact table\n")
    (d / "afile").write_text("I am a file\n")
    (d / "good.dump").write_text(GOOD_DUMP)
    (d / "novel.dump").write_text(GOOD_DUMP.replace("vx vy vz ", "").replace(" 0 0 0 0.001", " 0.001"))
    (d / "truncated.dump").write_text(GOOD_DUMP + GOOD_DUMP.replace("ITEM: TIMESTEP\n0", "ITEM: TIMESTEP\n10")[:150])
    (d / "changing.dump").write_text(GOOD_DUMP + GOOD_DUMP.replace("ITEM: TIMESTEP\n0", "ITEM: TIMESTEP\n10")
                                     .replace("ATOMS\n2", "ATOMS\n1").rsplit("\n2 1", 1)[0] + "\n")
    (d / "empty.h5").write_bytes(b"")
    with h5py.File(d / "notastore.h5", "w") as f:
        f["x"] = np.zeros(3)
    # damaged run stores: no box/hi, NaN and inf in a frame, NaN in a contact force, bytes overwritten
    _store_variant(REFERENCE_STORE, d / "nohi.h5", lambda f: f["box"].__delitem__("hi"))
    _store_variant(REFERENCE_STORE, d / "nanpos.h5", _set_row("frames/position", 1, 3, 0, np.nan))
    _store_variant(REFERENCE_STORE, d / "infvel.h5", _set_row("frames/velocity", 0, 0, 2, np.inf))
    _store_variant(REFERENCE_STORE, d / "nanforce.h5", _set_row("contacts/force", None, 0, 0, np.nan))
    _store_variant(REFERENCE_STORE, d / "shortframes.h5",
                   lambda f: (f["frames"].__delitem__("position"), f["frames"].create_dataset("position", data=np.zeros((1, 2, 3)))))
    raw = bytearray(REFERENCE_STORE.read_bytes())
    raw[101526:101526 + 64] = bytes(range(64))  # inside frame 3's compressed positions
    (d / "garbled.h5").write_bytes(bytes(raw))
    (d / "runs").mkdir()
    (d / "runs" / "broken").mkdir()
    (d / "runs" / "broken" / "campaign.json").write_text("{not json")
    (d / "c_scene.toml").write_text('[campaign]\noutput = "runs/c"\n[[case]]\nscene = "tubee"\nsize = "small"\n')
    (d / "c_file_out.toml").write_text('[campaign]\noutput = "afile"\n[[case]]\nscene = "tube"\nsize = "small"\n')
    (d / "c_key.toml").write_text('[campaign]\noutput = "runs/c"\n[[case]]\nscene = "tube"\nsize = "small"\nseed = [1]\n')
    (d / "c_longname.toml").write_text(f'[campaign]\nname = "{"a" * 5000}"\n[[case]]\nscene = "tube"\nsize = "small"\n')
    (d / "longvalue.toml").write_text(PAPER.replace("friction = 0.5", f'friction = "{"x" * 100_000}"', 1))
    # 10^6 cases from three lists of 100 (a file of 1.3 kB)
    (d / "c_million.toml").write_text(
        '[campaign]\noutput = "runs/c"\n[[case]]\nscene = "tube"\nsize = "small"\n'
        f'seeds = {list(range(1, 101))}\n[case.sweep]\nn_facets = {list(range(8, 108))}\n'
        f'settle_time = {[round(0.01 + i * 1e-4, 6) for i in range(100)]}\n')
    (d / "c_huge.toml").write_text('[campaign]\noutput = "runs/c"\n[[case]]\nscene = "tube"\nsize = "small"\n'
                                   'material = "huge.toml"\n')


CASES = [
    # dcw kernel
    ("kernel malformed TOML", ["kernel", "bad.toml"], "material file bad.toml: malformed TOML (Expected ']'"),
    ("kernel misspelled key", ["kernel", "typo.toml"], "particles.densty: unknown key (did you mean 'density'?)"),
    ("kernel restitution > 1", ["kernel", "restitution.toml"], "contact.restitution = 1.2: must lie in (0.0, 1.0]"),
    ("kernel packing fraction > 0.74", ["kernel", "dense.toml"],
     "particles.packing_fraction = 0.8: must lie in (0.0, 0.74048]"),
    ("kernel NaN diameter", ["kernel", "nan.toml"], "particles.diameter = nan: must be finite"),
    ("kernel wrong type", ["kernel", "wrongtype.toml"], "contact.kn = 'stiff': must be a number in N/m"),
    ("kernel missing file", ["kernel", "missing.toml"], "material file missing.toml: not found"),
    ("kernel bad contact table", ["kernel", "paper.toml", "--contacts", "table.csv"],
     "contact table table.csv: first line must be"),
    ("kernel diameter 1e308", ["kernel", "huge.toml"], "particles.diameter = 1e+308: must lie in [1e-06, 1.0] m"),
    ("kernel diameter 1e-300", ["kernel", "tiny.toml"], "particles.diameter = 1e-300: must lie in [1e-06, 1.0] m"),
    ("kernel Young's modulus 1e-300", ["kernel", "limp.toml"],
     "contact.youngs_modulus = 1e-300: must lie in [1000.0, 1e+13] Pa"),
    ("kernel damping 1e308", ["kernel", "damped.toml"], "contact.gamman = 1e+308: must lie in [0.0, 1e+18] 1/s"),
    ("kernel density 1e300", ["kernel", "heavy.toml"], "particles.density = 1e+300: must lie in [1.0, 100000.0] kg/m^3"),
    ("kernel /dev/zero", ["kernel", "/dev/zero"], "material file /dev/zero: not a regular file"),
    ("kernel FIFO", ["kernel", "pipe.toml"], "material file pipe.toml: not a regular file"),
    ("kernel directory", ["kernel", "folder.toml"], "material file folder.toml: is a directory"),
    ("kernel binary file", ["kernel", "binary.toml"], "material file binary.toml: not UTF-8 text"),
    ("kernel 2 MB file", ["kernel", "large.toml"], "material file large.toml: larger than 1048576 bytes"),
    ("kernel misspelled shipped name", ["kernel", "glas"], "material file glas: not found (did you mean 'glass'?)"),
    ("kernel empty name", ["kernel", ""], "material = '': empty; give a path to a TOML file or a shipped material"),
    ("solve empty material", ["solve", "tube", "--set", "material="],
     "material = '': empty; give a path to a TOML file or a shipped material"),
    ("kernel shipped name with .toml", ["kernel", "glass.toml"],
     "material file glass.toml: not found (did you mean 'glass'?)"),
    # dcw dem
    ("dem unknown scene", ["dem", "tubee", "--out", "runs/x"], "unknown scene 'tubee' (did you mean 'tube'?)"),
    ("dem theta >= 90", ["dem", "inclined", "--set", "theta_deg=95", "--out", "runs/x"],
     "theta_deg = 95.0: must lie in [0.0, 90.0) deg"),
    ("dem negative depth", ["dem", "inclined", "--set", "depth=-0.01", "--out", "runs/x"],
     "depth = -0.01: must lie in (0.0, inf) m"),
    ("dem misspelled parameter", ["dem", "inclined", "--set", "theta=20", "--out", "runs/x"],
     "unknown parameter 'theta' of scene inclined (did you mean 'theta_deg'?)"),
    ("dem wrong type", ["dem", "inclined", "--set", "theta_deg=steep", "--out", "runs/x"],
     "theta_deg = 'steep': expected a number"),
    ("dem infinite value", ["dem", "inclined", "--set", "theta_deg=inf", "--out", "runs/x"],
     "theta_deg = inf: must be a finite number, not nan or inf"),
    ("dem packing fraction > 0.74", ["dem", "shear_wave", "--set", "packing_fraction=0.8", "--out", "runs/x"],
     "packing_fraction = 0.8: must lie in [0.05, 0.74]"),
    ("dem output is a file", ["dem", "inclined", "--size", "small", "--out", "afile"],
     "--out afile: exists and is not a directory"),
    ("dem bad material file", ["dem", "inclined", "--set", "material=restitution.toml", "--out", "runs/x"],
     "contact.restitution = 1.2: must lie in (0.0, 1.0]"),
    ("dem diameter 1e308", ["dem", "tube", "--set", "material=huge.toml", "--out", "runs/x"],
     "particles.diameter = 1e+308: must lie in [1e-06, 1.0] m"),
    ("dem diameter 1e-300", ["dem", "tube", "--set", "material=tiny.toml", "--out", "runs/x"],
     "particles.diameter = 1e-300: must lie in [1e-06, 1.0] m"),
    ("dem newline in modes", ["dem", "shear_wave", "--set", "modes=1,\n2", "--out", "runs/x"],
     "modes = '1,\\n2': must be one line of printable text"),
    ("dem tab in material", ["dem", "tube", "--set", "material=pa\tper", "--out", "runs/x"],
     "material = 'pa\\tper': must be one line of printable text"),
    ("dem modes not integers", ["dem", "shear_wave", "--set", "modes=1;2", "--out", "runs/x"],
     "modes = '1;2': expected comma-separated positive integers"),
    ("dem modes trailing comma", ["dem", "shear_wave", "--set", "modes=1,2,", "--out", "runs/x"],
     "modes = '1,2,': expected comma-separated positive integers"),
    ("dem n_particles 1e8", ["dem", "shear_wave", "--set", "n_particles=1e8", "--out", "runs/x"],
     "n_particles = 100000000: must lie in [8, 10000000]"),
    ("dem n_particles 1.5", ["dem", "shear_wave", "--set", "n_particles=1.5", "--out", "runs/x"],
     "n_particles = 1.5: expected an integer"),
    ("dem too many particles", ["dem", "tube", "--set", "radius=1.5", "--out", "runs/x"],
     "scene tube: about 1.67e+07 particles of 0.002 m, more than 1e+07"),
    ("dem tube length 1e308", ["dem", "tube", "--set", "length=1e308", "--out", "runs/x"],
     "scene tube: about inf particles"),
    ("dem more steps than LIGGGHTS runs", ["dem", "tube", "--set", "duration=1e6", "--out", "runs/x"],
     "LIGGGHTS runs at most 2147483647 in one run"),
    ("dem stroke longer than the bed", ["dem", "vibrating_bed", "--set", "frequency=1e-308", "--out", "runs/x"],
     "the stroke a = gamma g / w^2 = inf m (gamma = 2.5, frequency = 1e-308 Hz) exceeds width = 0.03 m"),
    # dcw cg
    ("cg missing input", ["cg", "missing.h5", "--out", "f.h5"], "missing.h5: not found"),
    ("cg empty store", ["cg", "empty.h5", "--out", "f.h5"], "empty.h5: no frames"),
    ("cg not a store", ["cg", "notastore.h5", "--out", "f.h5"], "notastore.h5: not a dcw run store"),
    ("cg width <= 0", ["cg", "good.dump", "--timestep", "1e-5", "--fields", "density", "--width", "0", "--out", "f.h5"],
     "width = '0': must be a length > 0 (m)"),
    ("cg width 1e-300", ["cg", "good.dump", "--timestep", "1e-5", "--fields", "density", "--width", "1e-300", "--out",
                         "f.h5"], "width = 1e-300 m: its cells (a quarter of the cutoff) make"),
    ("cg width larger than box", ["cg", "good.dump", "--timestep", "1e-5", "--fields", "density", "--width", "0.5",
                                  "--out", "f.h5"], "width: kernel cutoff 0.5 m spans more than the grid's z extent"),
    ("cg dump without contacts", ["cg", "good.dump", "--timestep", "1e-5", "--fields", "contact_stress",
                                  "--out", "f.h5"], "fields contact_stress: the input has no contacts"),
    ("cg dump without velocities", ["cg", "novel.dump", "--timestep", "1e-5", "--out", "f.h5"],
     "novel.dump: columns vx, vy, vz missing"),
    ("cg truncated dump", ["cg", "truncated.dump", "--timestep", "1e-5", "--out", "f.h5"],
     "truncated.dump: line 20: the header claims 2 rows"),
    ("cg particle count changes", ["cg", "changing.dump", "--timestep", "1e-5", "--out", "f.h5"],
     "changing.dump: step 10 has 1 particles, step 0 has 2"),
    ("cg unknown field", ["cg", "good.dump", "--timestep", "1e-5", "--fields", "densty", "--out", "f.h5"],
     "--fields: 'densty' is not a field"),
    ("cg store without box/hi", ["cg", "nohi.h5", "--out", "f.h5"], "nohi.h5: no box/hi: not a complete dcw run store"),
    ("cg store NaN position", ["cg", "nanpos.h5", "--out", "f.h5"],
     "nanpos.h5: frame 1: NaN or inf in frames/position (particle id 4"),
    ("cg store inf velocity", ["cg", "infvel.h5", "--out", "f.h5"],
     "infvel.h5: frame 0: NaN or inf in frames/velocity (particle id 1"),
    ("cg store NaN contact force", ["cg", "nanforce.h5", "--fields", "contact_stress", "--out", "f.h5"],
     "nanforce.h5: frame 0: NaN or inf in contacts/force (row 0"),
    ("cg store frames of the wrong shape", ["cg", "shortframes.h5", "--out", "f.h5"],
     "shortframes.h5: frames/position has shape (1, 2, 3), expected (6, 268, 3)"),
    ("cg garbled store", ["cg", "garbled.h5", "--out", "f.h5"], "garbled.h5: frames/position[3] cannot be read, the file is damaged"),
    # dcw solve / stability
    ("solve negative grid", ["solve", "tube", "--grid", "-4"], "grid = -4: must be an integer >= 3"),
    ("solve grid of 2", ["solve", "inclined", "--grid", "2"], "grid = 2: must be an integer >= 3"),
    ("solve k < 0", ["solve", "inclined", "--set", "k=-1"], "k = -1.0: must be in [0, inf) 1/m"),
    ("solve theta out of range", ["solve", "inclined", "--set", "theta_deg=120"],
     "theta_deg = 120.0: must be in (0, 90) degrees"),
    ("solve nu + lam <= 0", ["solve", "shear_wave", "--set", "nu=0.001", "--set", "lam=-0.002"],
     "nu + lam = -0.001 (nu = 0.001, lam = -0.002): ill-posed, must be > 0 (m^2/s)"),
    ("solve t_end < 0", ["solve", "tube", "--set", "t_end=-1", "--integrator", "ssprk3"],
     "t_end = -1.0: must be in [0, inf) s"),
    ("solve unknown form", ["solve", "vibrating_bed", "--set", "form=printed"],
     "form = 'printed': must be one of paper, consistent"),
    ("solve misspelled parameter", ["solve", "tube", "--set", "nuu=0.01"],
     "unknown parameter 'nuu' of the tube problem (did you mean 'nu'?)"),
    ("solve t_end 1e300", ["solve", "tube", "--integrator", "ssprk3", "--set", "t_end=1e300"],
     "ssprk3 on grid = 64: about 8.5e+305 time steps, above --max-steps 1e+07"),
    ("solve t_end 1e308", ["solve", "shear_wave", "--set", "t_end=1e308"],
     "ssprk3 on grid = 64: more than 1e308 time steps, above --max-steps 1e+07"),
    ("solve grid 1e6", ["solve", "shear_wave", "--grid", "1000000"],
     "grid = 1000000: about 3 GB (2e+06 unknowns x 1500 bytes), above --max-memory-gb 2"),
    ("solve --set grid", ["solve", "shear_wave", "--set", "grid=1e6"],
     "--set grid=1e6: the grid is an option, not a parameter; use --grid N"),
    ("solve ladder to 1e6", ["solve", "shear_wave", "--ladder", "16,1000000"],
     "--ladder 16,1000000: grid = 1000000: about 3 GB"),
    ("solve ladder beyond --max-steps", ["solve", "shear_wave", "--ladder", "16,32", "--max-steps", "100"],
     "--ladder 16,32: about 596 time steps over its 6 solves, above --max-steps 100"),
    ("solve --max-steps 0", ["solve", "tube", "--max-steps", "0"], "argument --max-steps: '0': must be a positive finite number"),
    ("solve --max-memory-gb above the machine", ["solve", "tube", "--set", "nu=1e-4", "--max-memory-gb", "1e308"],
     "argument --max-memory-gb: 1e+308: above this machine's memory"),
    ("cg --max-memory-gb above the machine", ["cg", "good.dump", "--timestep", "1e-5", "--max-memory-gb", "1e308",
                                              "--out", "f.h5"], "argument --max-memory-gb: 1e+308: above this machine's memory"),
    ("cg --rdf 1e9 bins", ["cg", "good.dump", "--timestep", "1e-5", "--fields", "density", "--rdf", "1000000000", "--out", "f.h5"],
     "--rdf 1000000000: g(s) over 1 frames would need about 40 GB, more than the limit 4 GB"),
    ("cg --average phase:1e8", ["cg", "good.dump", "--timestep", "1e-5", "--fields", "density", "--average", "phase:100000000",
                                "--period", "0.01", "--out", "f.h5"],
     "average = phase:100000000: more phase bins than the 1 frames selected; give at most phase:1"),
    ("campaign name of 5000 characters", ["campaign", "c_longname.toml"],
     "'aaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaa...aaaa"),
    ("material value of 100 000 characters", ["kernel", "longvalue.toml"], "friction = 'xxxxxxxxxx"),
    ("solve --out name of 303 bytes", ["solve", "tube", "--set", "nu=1e-4", "--out", "b" * 300 + ".h5"],
     "File name too long: "),
    ("dem --out name of 300 bytes", ["dem", "tube", "--size", "small", "--out", "b" * 300],
     "(a name of 300 bytes in it; this file system allows 255); choose a shorter name"),
    ("cg --out name of 303 bytes", ["cg", "good.dump", "--timestep", "1e-5", "--fields", "density", "--out",
                                    "b" * 300 + ".h5"], "(a name of 303 bytes in it; this file system allows 255)"),
    ("campaign --max-cases above the ceiling", ["campaign", "c_million.toml", "--max-cases", "100000000"],
     "--max-cases = 100,000,000: above the most one campaign holds (100,000"),
    ("campaign 10^6 cases", ["campaign", "c_million.toml", "--max-cases", "100000"],
     "expands to 1,000,000 cases (c_million.toml: case[0] alone to 1,000,000), above the limit of 100,000"),
    ("solve --max-memory-gb nan", ["solve", "tube", "--max-memory-gb", "nan"],
     "argument --max-memory-gb: 'nan': must be a positive finite number"),
    ("solve R 1e300", ["solve", "tube", "--set", "R=1e300"],
     "R = 1e+300: outside the range the solvers handle, |R| in [1e-30, 1e+30]"),
    ("solve h 1e-308", ["solve", "inclined", "--set", "h=1e-308"],
     "h = 1e-308: outside the range the solvers handle, |h| in [1e-30, 1e+30]"),
    ("solve material twice", ["solve", "inclined", "--set", "material=paper", "--set", "nu=0.1"],
     "nu given twice: --set nu=0.1 and material = 'paper'"),
    ("solve material for the dimensionless bed", ["solve", "vibrating_bed", "--set", "material=paper"],
     "material = 'paper': the vibrating_bed problem is in the paper's dimensionless units"),
    ("solve missing material", ["solve", "tube", "--set", "material=soft.toml"],
     "material file soft.toml: not found; give a path to a TOML file or a shipped material"),
    ("solve material diameter 1e308", ["solve", "shear_wave", "--set", "model=nonlocal", "--set", "material=huge.toml"],
     "particles.diameter = 1e+308: must lie in [1e-06, 1.0] m"),
    ("stability nu <= 0", ["stability", "vibrating_bed", "--set", "nu=-0.3"], "nu = -0.3: ill-posed, must be > 0"),
    ("stability unknown scene", ["stability", "tubee"], "argument scene: invalid choice: 'tubee'"),
    ("stability negative dt", ["stability", "tube", "--dt=-1e-5"], "argument --dt: '-1e-5': must be a positive finite number"),
    ("stability NaN dt", ["stability", "tube", "--dt", "nan"], "argument --dt: 'nan': must be a positive finite number"),
    ("stability inf dt", ["stability", "tube", "--dt", "inf"], "argument --dt: 'inf': must be a positive finite number"),
    ("stability zero dt", ["stability", "tube", "--dt", "0"], "argument --dt: '0': must be a positive finite number"),
    ("stability dt not a number", ["stability", "tube", "--dt", "1e-5s"], "argument --dt: '1e-5s': expected a number"),
    ("stability dt twice", ["stability", "shear_wave", "--dt", "1e-5", "--set", "dt=1e-5"],
     "dt given twice: use either --dt or --set dt="),
    ("stability tube grid 1e7", ["stability", "tube", "--grid", "10000000"],
     "grid = 10000000: about 15 GB (1e+07 unknowns x 1500 bytes), above --max-memory-gb 2"),
    # dcw campaign / report
    ("campaign unknown scene", ["campaign", "c_scene.toml"], "unknown scene 'tubee' (did you mean 'tube'?)"),
    ("campaign output is a file", ["campaign", "c_file_out.toml"], "afile': is a file, not a directory"),
    ("campaign misspelled key", ["campaign", "c_key.toml"], "case[0].seed: unknown key (did you mean 'seeds'?)"),
    ("campaign missing file", ["campaign", "nope.toml"], "campaign file nope.toml: not found"),
    ("campaign /dev/zero", ["campaign", "/dev/zero"], "campaign file /dev/zero: not a regular file"),
    ("campaign FIFO", ["campaign", "pipe.toml"], "campaign file pipe.toml: not a regular file"),
    ("campaign 2 MB file", ["campaign", "large.toml"], "campaign file large.toml: larger than 1048576 bytes"),
    ("campaign binary file", ["campaign", "binary.toml"], "campaign file binary.toml: not UTF-8 text"),
    ("campaign material diameter 1e308", ["campaign", "c_huge.toml"],
     "particles.diameter = 1e+308: must lie in [1e-06, 1.0] m"),
    ("report not a run directory", ["report", "runs"], "runs: no campaign.json"),
    ("report corrupt campaign.json", ["report", "runs/broken"], "its campaign.json is damaged (truncated or not JSON)"),
    # outputs that cannot be written, NaN on the command line
    ("solve output under a file", ["solve", "tube", "--out", "afile/sol.h5"], "output afile/sol.h5: afile is a file"),
    ("solve output is a directory", ["solve", "tube", "--out", "."], "--out .: is a directory; give a file path"),
    ("solve NaN parameter", ["solve", "tube", "--set", "nu=nan"], "nu = nan: must be a finite number, not nan or inf"),
    ("stability NaN parameter", ["stability", "tube", "--set", "nu=nan"],
     "nu = nan: must be a finite number, not nan or inf"),
    ("dem NaN parameter", ["dem", "inclined", "--set", "theta_deg=nan", "--out", "runs/x"],
     "theta_deg = nan: must be a finite number, not nan or inf"),
    ("cg store not HDF5", ["cg", "afile", "--out", "out.h5"], "afile: line 1: expected 'ITEM: TIMESTEP'"),
]


def snapshot(d: Path) -> dict:
    return {str(p.relative_to(d)): (p.stat().st_size, p.stat().st_mtime_ns) for p in sorted(d.rglob("*"))}


@pytest.mark.parametrize("name, args, expected", CASES, ids=[c[0] for c in CASES])
def test_bad_input(tmp_path, name, args, expected):
    setup_files(tmp_path)
    before = snapshot(tmp_path)
    env = dict(os.environ, PYTHONWARNINGS="ignore")
    proc = subprocess.run([sys.executable, "-m", "dem_cases.cli", *args], cwd=tmp_path, capture_output=True,
                          text=True, timeout=120, env=env)
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert proc.returncode == 2, f"exit {proc.returncode}; stderr: {proc.stderr[-2000:]}"
    assert "Traceback" not in proc.stderr
    assert len(lines) == 1 and lines[0].startswith("error: "), proc.stderr[-2000:]
    assert expected in lines[0], lines[0]
    assert len(lines[0]) < 1000, f"a line of {len(lines[0])} characters"  # a long value is cut to its ends
    assert ".partial" not in lines[0], "the message names a temporary, not the user's path"
    assert snapshot(tmp_path) == before, "the command changed the directory"


def test_unreadable_material_file(tmp_path):
    """A material file that open() refuses with EACCES (injected at the open call, since the tests run
    as root, who reads any file): one line naming the file and the reason, exit 2."""
    p = tmp_path / "secret.toml"
    p.write_text(PAPER)
    inject = ("import builtins, errno, os, sys\n"
              "real_open = builtins.open\n"
              "def guarded(file, *a, **k):\n"
              "    if os.fspath(file).endswith('secret.toml'):\n"
              "        raise PermissionError(errno.EACCES, os.strerror(errno.EACCES), os.fspath(file))\n"
              "    return real_open(file, *a, **k)\n"
              "builtins.open = guarded\n"
              "from dem_cases.cli import main\n"
              "sys.exit(main(sys.argv[1:]))\n")
    proc = subprocess.run([sys.executable, "-c", inject, "kernel", str(p)], capture_output=True, text=True,
                          cwd=ROOT, timeout=120)
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr
    assert lines == [f"error: material file {p}: cannot be read (Permission denied)"]


@pytest.mark.skipif(os.geteuid() == 0, reason="root reads any file")
def test_unreadable_material_file_by_permissions(tmp_path):
    p = tmp_path / "secret.toml"
    p.write_text("[particles]\n")
    p.chmod(0)
    proc = subprocess.run([sys.executable, "-m", "dem_cases.cli", "kernel", str(p)], capture_output=True, text=True)
    assert proc.returncode == 2 and "secret.toml" in proc.stderr and "Traceback" not in proc.stderr


def test_matrix_is_large_enough():
    commands = {c[1][0] for c in CASES}
    assert len(CASES) >= 100 and commands == {"kernel", "dem", "cg", "solve", "stability", "campaign", "report"}
    assert len({c[0] for c in CASES}) == len(CASES)
    # every expected text is a real piece of a message, not a letter that any message contains
    assert all(len(c[2]) >= 15 for c in CASES), [c[0] for c in CASES if len(c[2]) < 15]


@pytest.mark.parametrize("args", [["solve", "shear_wave", "--set", "nu=1e300", "--json"],
                                  ["solve", "inclined", "--set", "g=1e308"]])
def test_extreme_but_finite_values_answer_without_traceback(tmp_path, args):
    """Finite but absurd coefficients: a result or one error line, never a traceback or warning spill."""
    proc = subprocess.run([sys.executable, "-m", "dem_cases.cli", *args], cwd=tmp_path, capture_output=True,
                          text=True, timeout=120)
    assert "Traceback" not in proc.stderr and "Warning" not in proc.stderr
    assert proc.returncode in (0, 1, 2)
    if proc.returncode:
        assert len(proc.stderr.strip().splitlines()) == 1
