"""A scene's analysis in a campaign as one typed plug-in: what it needs of the stored run, its
fits, its continuum solve and its record (with its own section and figures for the page).

In the shape of MDAnalysis' ``AnalysisBase`` (the pass calls prepare / single frame / conclude) and
py-pde's separation of equation and solver, a :class:`ScenePlugin` writes four steps and the
pipeline runs every scene the same way (:meth:`ScenePlugin.run`):

1. ``analyses(ctx) -> {name: coarse.analysis.Analysis}``: what it needs of the stored run; one pass
   over the store reads each frame once for all of them (timed as the ``cg`` stage);
2. ``fit(ctx, cg) -> Results``: the kernel's values at the state the DEM ran at and its fits
   (``reports.estimate.Estimate`` values, units carried);
3. ``solve(ctx, cg, fitted) -> Results``: its continuum problem(s) set up from the fits, one solve
   per variant (kernel g = 1, measured contacts, best fit), with their comparisons to the DEM;
4. ``record(ctx, cg, fitted, solved) -> reports.record.CaseRecord``: the common sections every
   scene has (kernel, fits, comparisons, profiles, verdict, ...), its own ``section`` (JSON) and
   its ``figures`` (drawn by kind on the page, ``reports.figures``).

Registration is by file, as the scenes': ``dem_cases/pipeline/<scene>.py`` defines ``PLUGIN``, an
instance; a plug-in module from outside the package defines ``PLUGIN`` too (``continuum.extensions``).
Its page section is ``reports/templates/scenes/<scene>.html.j2`` (or a plug-in's ``SECTION``).
"""
from __future__ import annotations

import importlib
import pkgutil
from pathlib import Path

from coarse.analysis import Results, run_named
from continuum import extensions
from dem_cases.errors import DemInputError
from dem_cases.frame_sources import StoreSource


class ScenePlugin:
    """Base of the scene plug-ins (module doc); a subclass sets ``scene`` and writes the four steps."""

    #: the DEM scene (``dem_cases.scenes``) whose runs this plug-in analyses
    scene: str = ""

    def analyses(self, ctx) -> dict:
        raise NotImplementedError

    def fit(self, ctx, cg: Results) -> Results:
        raise NotImplementedError

    def solve(self, ctx, cg: Results, fitted: Results) -> Results:
        raise NotImplementedError

    def record(self, ctx, cg: Results, fitted: Results, solved: Results):
        raise NotImplementedError

    def run(self, ctx):
        """The four steps in order: the same for every scene."""
        cg = analyse_store(ctx, self.analyses(ctx))
        fitted = self.fit(ctx, cg)
        solved = self.solve(ctx, cg, fitted)
        return self.record(ctx, cg, fitted, solved)


def analyse_store(ctx, analyses):
    """One pass over the case's store (``coarse.analysis``): every frame any analysis wants is read
    once. Timed as the ``cg`` stage. ``analyses``: a dict of named analyses (returns their
    :class:`Results` under the names) or a list (returns their results in order)."""
    with ctx.stage("cg"), StoreSource(ctx.store_path) as src:
        ctx.system = src.system
        named = analyses if isinstance(analyses, dict) else {str(i): a for i, a in enumerate(analyses)}
        results = run_named(src, named, progress=ctx.progress)
    return results if isinstance(analyses, dict) else list(results.values())


#: Modules of this package that are no scene's plug-in.
NOT_PLUGINS = ("plugin", "budget")


def _shipped() -> dict:
    here = Path(__file__).resolve().parent
    names = sorted(m.name for m in pkgutil.iter_modules([str(here)]) if not m.name.startswith("_")
                   and m.name not in NOT_PLUGINS)
    return {name: importlib.import_module(f"dem_cases.pipeline.{name}").PLUGIN for name in names}


#: Every plug-in by its scene: the shipped ones and those of the plug-in modules (looked up at first use).
PLUGINS = extensions.Registry(_shipped, "PLUGIN", lambda p: p.scene, "campaign plug-in")


def plugin_for(scene: str) -> ScenePlugin:
    """The plug-in of a scene; an error naming the scenes that have one."""
    if scene not in PLUGINS:
        raise DemInputError(f"scene {scene!r} has no campaign plug-in; plug-ins: {', '.join(PLUGINS)}")
    return PLUGINS[scene]
