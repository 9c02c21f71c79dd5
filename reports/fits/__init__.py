"""Fits with uncertainties of the DEM fields of each scene.

``common``: the one least-squares core, FitResult, the delta method, seed combination, and the
comparison of a DEM estimate with a reference (``compare_to_reference``);
``ringdown`` (shear_wave), ``tube``, ``inclined``, ``rolls`` (vibrating_bed); ``units``: results in
d and sqrt(d/g) (or W and sqrt(W/g)). Pure functions, arrays in, frozen dataclasses out, SI units.
"""
