"""Coarse-graining of particle data into continuum fields (kernels, geometries, fields, checks).

Arrays in, arrays out; never imports continuum or dem_cases.
"""
