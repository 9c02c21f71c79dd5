"""Coarse-graining of particle data into continuum fields (kernels, geometries, fields, checks).

Arrays in, arrays out; never imports continuum or dem_cases. Modules:

- :mod:`coarse.kernels`  — Lucy, Gaussian, Heaviside (tensor products of 1D factors) and the radial
  Lucy kernel (``lucy_radial``), width convention
- :mod:`coarse.grid`     — domains, grids (profiles, planes, volumes, radial, r–z), cell vs node sampling
- :mod:`coarse.scatter`  — compiled deposition loops (numba)
- :mod:`coarse.fields`   — :class:`CoarseGrainer`: density … contact stress, boundary force of a frame
- :mod:`coarse.contacts` — base particles as boundary, contact points, the per-contact table
- :mod:`coarse.averaging`— time and phase averages with block-average errors
- :mod:`coarse.checks`   — integrals, continuity and momentum-balance residuals
"""
import importlib

# Lazy: `dem_cases.cli` imports coarse.errors for every command, and numba should not load then.
_EXPORTS = {"FIELDS": "fields", "BoundaryContacts": "fields", "CoarseGrainer": "fields", "Contacts": "fields",
            "FrameFields": "fields", "Particles": "fields", "Domain": "grid", "Grid": "grid",
            "parse_geometry": "grid", "Kernel": "kernels", "parse_width": "kernels"}
__all__ = sorted(_EXPORTS)


def __getattr__(name):
    if name in _EXPORTS:
        return getattr(importlib.import_module(f"coarse.{_EXPORTS[name]}"), name)
    raise AttributeError(f"module 'coarse' has no attribute {name!r}")
