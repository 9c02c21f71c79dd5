"""Fits and comparisons of stored DEM and continuum results, figures, and the HTML report."""
