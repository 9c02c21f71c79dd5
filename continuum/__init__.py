"""Continuum side: the paper's force laws (3)-(13), the kernel integrals nu and lambda of (27),
grid operators, one problem module per scene, time integrators and stability analysis.

Arrays in, arrays out; never imports coarse or dem_cases.
"""
