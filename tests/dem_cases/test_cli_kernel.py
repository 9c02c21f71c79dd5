"""`dcw kernel` end to end: every normal model with every tangential setting, and bad files."""
import json
import subprocess
import sys

import pytest

MODEL_KEYS = {
    "hertz": 'youngs_modulus = 5e6\npoisson_ratio = 0.45\nrestitution = 0.5\n',
    "hooke": 'youngs_modulus = 5e6\npoisson_ratio = 0.45\nrestitution = 0.5\ncharacteristic_velocity = 0.5\n',
    "hertz/stiffness": 'kn = 3e6\nkt = 1e6\ngamman = 2e4\ngammat = 5e3\n',
    "hooke/stiffness": 'kn = 2000.0\nkt = 571.4\ngamman = 5000.0\ngammat = 1000.0\n',
}
PARTICLES = "[particles]\ndiameter = 0.002\ndensity = 2500.0\npacking_fraction = 0.6\n"


def dcw(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "dem_cases.cli", *args], capture_output=True, text=True, cwd=cwd)


def material_text(normal, tangential):
    keys = MODEL_KEYS[normal]
    if tangential == "off":
        keys = "\n".join(l for l in keys.splitlines() if not l.startswith(("kt", "gammat"))) + "\n"
        friction = ""
    else:
        friction = "friction = 0.5\n"
    return (PARTICLES + f'[contact]\nnormal = "{normal}"\ntangential = "{tangential}"\n' + friction + keys)


def test_json_for_every_normal_and_tangential_model(tmp_path):
    paths = []
    for normal in MODEL_KEYS:
        for tangential in ("no_history", "history", "off"):
            p = tmp_path / f"{normal.replace('/', '_')}_{tangential}.toml"
            p.write_text(material_text(normal, tangential))
            paths.append((normal, tangential, p))
    proc = dcw("kernel", "--json", *[str(p) for _, _, p in paths])
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert len(out) == 12
    for (normal, tangential, _), row in zip(paths, out):
        for key in ("nu_closed_form", "lambda_closed_form", "nu_cubature", "lambda_cubature", "kappa",
                    "number_density", "cubature_error_estimate", "agree", "message"):
            assert key in row
        assert row["nu_cubature"] > 0
        assert row["cubature_error_estimate"] < 1e-9 * row["nu_cubature"]
        # The printed closed forms hold exactly when there is no tangential dashpot.
        assert row["agree"] is (tangential == "off"), (normal, tangential)
        assert row["in_paper_family"] is (tangential != "history")
        assert row["lambda_closed_form"] == pytest.approx(row["lambda_cubature"], rel=1e-9)


def test_planar_and_contact_table(tmp_path):
    """The paper material by hand: hooke/stiffness gives constant dashpots c_n = γ_n m*, c_t = γ_t m*
    (m* = m/2, γ_n = 5000, γ_t = 1000 1/s) over 0 < s < d, so with n = 0.6/(π d³/6) and κ = n/m:
    3D ν = κ ∫4πs⁴(c_n/30 + 2c_t/15) ds = 432 d², λ = κ ∫4πs⁴(c_n − c_t)/15 ds = 384 d², and the
    printed ν = (2πκ/15)∫s⁴(c_n − 4c_t) ds = 48 d²; planar (n = 0.82/(π d²/4)) ν = λ = 410 d².
    40 identical contacts at s = 1.99 mm among 20 particles: ν = Σ (2/m) s²(c_n/30 + 2c_t/15) / 20
    = 600 s², λ = 2 s²(γ_n − γ_t)/15 · 2 = 533.3 s²."""
    from dem_cases.contact_table import write_contact_table
    import numpy as np
    d = 0.002
    n, s = 40, d - 1e-5
    table = tmp_path / "contacts.csv"
    write_contact_table(table, np.arange(n), np.arange(n) + 1, np.full(n, 1e-3), np.full(n, 1e-3),
                        np.full(n, 1.0472e-5), np.full(n, 1.0472e-5), np.full(n, s), n_particles=20)
    proc = dcw("kernel", "dem_cases/materials/paper.toml", "--contacts", str(table), "--json")
    assert proc.returncode == 0, proc.stderr
    row = json.loads(proc.stdout)
    assert row["nu_measured_contacts"] == pytest.approx(600 * s ** 2, rel=1e-12)
    assert row["lambda_measured_contacts"] == pytest.approx(1600 / 3 * s ** 2, rel=1e-12)
    assert row["nu_cubature"] == pytest.approx(432 * d ** 2, rel=1e-9)
    assert row["lambda_cubature"] == pytest.approx(384 * d ** 2, rel=1e-9)
    assert row["nu_consistent_closed_form"] == pytest.approx(432 * d ** 2, rel=1e-12)
    assert row["nu_closed_form"] == pytest.approx(48 * d ** 2, rel=1e-12)
    assert row["number_density"] == pytest.approx(0.6 / (np.pi * d ** 3 / 6), rel=1e-12)
    proc2 = dcw("kernel", "dem_cases/materials/paper.toml", "--planar", "--json")
    row2 = json.loads(proc2.stdout)
    assert row2["dimension"] == 2 and row2["agree"] is True
    assert row2["number_density"] == pytest.approx(0.82 / (np.pi * d ** 2 / 4), rel=1e-12)
    for key in ("nu_cubature", "lambda_cubature", "nu_closed_form", "lambda_closed_form"):
        assert row2[key] == pytest.approx(410 * d ** 2, rel=1e-9), key
    text = dcw("kernel", "dem_cases/materials/paper.toml").stdout
    assert "m^2/s" in text
    assert f"{'cubature (used)':26s}{432 * d ** 2:12.5e} {384 * d ** 2:15.5e}" in text


@pytest.mark.parametrize("edit, key", [
    (lambda t: t.replace("kn = 2000.0\n", ""), "contact.kn"),
    (lambda t: t + "youngs_modulus = 5e6\n", "contact.youngs_modulus"),
    (lambda t: t.replace("diameter = 0.002", "diameter = -0.002"), "particles.diameter"),
    (lambda t: t.replace("packing_fraction = 0.6", "packing_fraction = 0.8"), "particles.packing_fraction"),
    (lambda t: t.replace("friction = 0.5", "friction = -1.0"), "contact.friction"),
    (lambda t: t.replace('"hooke/stiffness"', '"hook"'), "contact.normal"),
    (lambda t: t.replace("[contact]", "[contact"), "malformed TOML"),
])
def test_bad_material_files_exit_2_with_one_line(tmp_path, edit, key):
    p = tmp_path / "m.toml"
    p.write_text(edit(material_text("hooke/stiffness", "no_history")))
    proc = dcw("kernel", str(p))
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and key in lines[0]
    assert "Traceback" not in proc.stderr and proc.stdout == ""


def test_restitution_outside_range_exit_2(tmp_path):
    p = tmp_path / "m.toml"
    p.write_text(material_text("hertz", "history").replace("restitution = 0.5", "restitution = 1.5"))
    proc = dcw("kernel", str(p))
    assert proc.returncode == 2 and "contact.restitution" in proc.stderr


def test_missing_file_and_usage_errors(tmp_path):
    proc = dcw("kernel", str(tmp_path / "nope.toml"))
    assert proc.returncode == 2 and "not found" in proc.stderr
    proc = dcw("kernel")
    assert proc.returncode == 2 and proc.stderr.startswith("error:")


def test_a_reader_that_goes_away_ends_it_quietly():
    """`dcw kernel paper | head -3`: the reader closes the pipe; no traceback, SIGPIPE's exit code."""
    proc = subprocess.Popen([sys.executable, "-m", "dem_cases.cli", "kernel", "paper"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)
    proc.stdout.close()  # gone before the first line
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=120) == 141 and err == ""
    shell = subprocess.run(f"{sys.executable} -m dem_cases.cli kernel paper paper glass | head -3", shell=True,
                           capture_output=True, text=True)
    assert len(shell.stdout.splitlines()) == 3 and "Traceback" not in shell.stderr
