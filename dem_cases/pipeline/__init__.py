"""The per-case pipeline of a campaign: DEM run -> run store -> CG -> fits -> continuum solves -> record.

One module per scene (``dem_cases/pipeline/<scene>.py``) defines ``analyse(ctx) -> dict``: the CG
of the fields its comparison needs, its fits, its continuum solves with (a) nu, lambda from the
kernel with g = 1, (b) from the kernel with the contacts measured in this run, (c) the best fit, and
the record the report reads. What every scene shares — running the DEM, the kernel values, timing
of stages — lives here.
"""
from __future__ import annotations

import importlib
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

from dem_cases.campaign import CaseSpec


def scene_overrides(spec: CaseSpec) -> dict:
    return {**spec.params, "material": spec.material, "seed": spec.seed}


def validate_case(spec: CaseSpec):
    """Build the scene's parameters for a case (raises the scene's input error on a bad value)."""
    from dem_cases.scenes import get_scene

    scene = get_scene(spec.scene)
    return scene.make_params(scene_overrides(spec), spec.size)


@dataclass
class CaseContext:
    """What a scene's ``analyse`` gets: the spec, the scene, its parameters and material, the store."""

    spec: CaseSpec
    directory: Path
    scene: object
    params: object
    material: object
    store_path: Path
    dem_summary: dict
    timings: dict = field(default_factory=dict)

    @contextmanager
    def stage(self, name: str):
        """Time a stage; the record's ``wall_time_s`` collects them."""
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self.timings[name] = self.timings.get(name, 0.0) + time.perf_counter() - t0


def run_case(spec: CaseSpec, directory: Path) -> dict:
    """Run the DEM for ``spec`` in ``directory/dem`` (reusing a complete store), then the scene's analysis."""
    from dem_cases.runner import run_case as run_dem
    from dem_cases.scenes import get_scene
    from dem_cases.store import RunStore

    scene = get_scene(spec.scene)
    params, material = scene.make_params(scene_overrides(spec), spec.size)
    dem_dir = directory / "dem"
    timings = {}
    t0 = time.perf_counter()
    summary = run_dem(scene, params, material, dem_dir, n_procs=spec.np, progress=False)
    timings["dem"] = time.perf_counter() - t0
    store_path = dem_dir / "run.h5"
    with RunStore(store_path) as st:
        timings["liggghts_loop"] = float(st.attrs.get("loop_time_s") or 0.0)
    ctx = CaseContext(spec=spec, directory=directory, scene=scene, params=params, material=material,
                      store_path=store_path, dem_summary=summary, timings=timings)
    module = importlib.import_module(f"{__name__}.{spec.scene}")
    record = module.analyse(ctx)
    record.setdefault("scene", spec.scene)
    record.setdefault("label", spec.label())
    record.setdefault("spec", spec.to_dict())
    record["wall_time_s"] = {**ctx.timings, **record.get("wall_time_s", {})}
    return record
