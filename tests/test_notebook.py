"""examples/quickstart.ipynb runs top to bottom in a real Jupyter kernel (nbclient) and prints what
it should: the kernel's nu with the sign error of the printed form, coarse-grained profiles that
keep the mass, and the continuum profile of (37) with the kernel's nu.

The fast test loads the store shipped with the workbench (about 15 s); the slow one runs a fresh
small LIGGGHTS case with the paper material from inside the notebook."""
from __future__ import annotations

import json
import math
from importlib.resources import files
from pathlib import Path

import numpy as np
import pytest

nbformat = pytest.importorskip("nbformat", reason="nbformat is a test extra: run `make setup`")
nbclient = pytest.importorskip("nbclient", reason="nbclient is a test extra: run `make setup`")
pytest.importorskip("ipykernel", reason="ipykernel is a test extra: run `make setup`")

NOTEBOOK = Path(__file__).resolve().parents[1] / "examples" / "quickstart.ipynb"
SHIPPED = files("dem_cases") / "data" / "cg_reference" / "inclined_small.run.h5"
G = 9.81  # m/s^2, the continuum problem's default
K_SLIP = 500.0  # 1/m, the continuum problem's default slip coefficient of (36)


def execute(tmp_path, **settings):
    """Run the notebook in ``tmp_path`` with the named parameter lines of its first code cell
    replaced (``RUN_DEM=True`` ...); return the executed notebook and its summary (last cell)."""
    nb = nbformat.read(NOTEBOOK, as_version=4)
    first = next(c for c in nb.cells if c.cell_type == "code")
    lines = first.source.splitlines()
    for key, value in settings.items():
        hits = [i for i, line in enumerate(lines) if line.startswith(f"{key} =")]
        assert len(hits) == 1, f"parameter {key} not found once in the notebook's first code cell"
        lines[hits[0]] = f"{key} = {value!r}"
    first.source = "\n".join(lines)
    nbclient.NotebookClient(nb, timeout=600, kernel_name="python3",
                            resources={"metadata": {"path": str(tmp_path)}}).execute()
    last = nb.cells[-1]
    text = "".join(o.get("text", "") for o in last.outputs if o.get("output_type") == "stream")
    return nb, json.loads(text.strip().splitlines()[-1])


def images(nb) -> int:
    return sum("image/png" in o.get("data", {}) for c in nb.cells if c.cell_type == "code" for o in c.outputs)


def surface_velocity(nu, theta_deg, h):
    """u(h) of (37) with (35) and the slip condition (36), by hand: g sin(theta) (h/(k nu) + h^2/(2 nu))."""
    s = G * math.sin(math.radians(theta_deg))
    return s * (h / (K_SLIP * nu) + h * h / (2.0 * nu))


def check_profile(summary, store, material):
    """The notebook's DEM numbers against the coarse-graining library called directly."""
    from dem_cases import coarse_graining as cgl

    fields = cgl.compute(cgl.parameters(input=str(store), geometry="profile:z", fields=["density", "velocity"],
                                        width="1d", average="time")).fields
    z, rho, u = fields.coords["z"], fields.fields["density"], fields.fields["velocity"][:, 0]
    flowing = rho > 0.5 * rho.max()
    from dem_cases.store import RunStore

    with RunStore(store) as rs:
        base_z = rs.attrs["scene_attrs"].get("base_surface_z", 0.0)
        assert summary["theta_deg"] == rs.attrs["params"]["theta_deg"]
        assert summary["n_frames"] == rs.n_frames
    assert summary["h_m"] == pytest.approx(z[flowing].max() - base_z, rel=1e-12)
    assert summary["u_dem_max_m_s"] == pytest.approx(np.nanmax(u[flowing]), rel=1e-12)
    assert summary["mass_rel_error"] < 1e-12
    assert summary["material"] == material


def test_quickstart_loads_the_shipped_store(tmp_path):
    nb, summary = execute(tmp_path)
    # glass (hertz + history): the printed nu is negative, the cubature positive (docs/findings.md)
    assert summary["nu_printed_m2_s"] == pytest.approx(-3.644e-3, rel=1e-3)
    assert summary["nu_cubature_m2_s"] == pytest.approx(6.719e-3, rel=1e-3)
    check_profile(summary, SHIPPED, "glass")
    assert 0.005 < summary["h_m"] < 0.012  # the 8 mm layer of the small inclined case, dilated by the flow
    assert summary["u_continuum_surface_m_s"] == pytest.approx(
        surface_velocity(summary["nu_cubature_m2_s"], summary["theta_deg"], summary["h_m"]), rel=1e-9)
    assert images(nb) == 1
    assert list(tmp_path.iterdir()) == []  # loading writes nothing
    warned = [o.get("text", "") for c in nb.cells if c.cell_type == "code" for o in c.outputs
              if o.get("name") == "stderr" or "Warning" in o.get("text", "")]
    assert warned == []  # e.g. tqdm's "IProgress not found" when MDAnalysis is imported in a kernel


@pytest.mark.slow
@pytest.mark.liggghts
def test_quickstart_runs_a_fresh_case(tmp_path):
    nb, summary = execute(tmp_path, RUN_DEM=True, MATERIAL="paper")
    store = tmp_path / "runs" / "quickstart" / "run.h5"
    assert store.is_file()
    # paper (hooke/stiffness, viscous tangential force): printed 1.92e-4, cubature 1.728e-3 m^2/s
    assert summary["nu_printed_m2_s"] == pytest.approx(1.92e-4, rel=1e-6)
    assert summary["nu_cubature_m2_s"] == pytest.approx(1.728e-3, rel=1e-6)
    check_profile(summary, store, "paper")
    assert summary["u_continuum_surface_m_s"] == pytest.approx(
        surface_velocity(summary["nu_cubature_m2_s"], summary["theta_deg"], summary["h_m"]), rel=1e-9)
    assert images(nb) == 1
