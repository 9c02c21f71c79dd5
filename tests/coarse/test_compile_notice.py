"""The compile notice listens to every numba compilation in the process, so it must let other
libraries' functions pass: py-pde compiles functions whose ``__module__`` is None."""
import subprocess
import sys
import textwrap


def _run(code: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True, timeout=300)


def test_a_numba_function_without_module_compiles_after_coarse_is_imported():
    res = _run("""
        import coarse.kernels, numba
        namespace = {}                      # no __name__: the function's __module__ is None
        exec("def twice(x):\\n    return 2 * x\\n", namespace)
        twice = namespace["twice"]
        assert twice.__module__ is None
        print(numba.njit(twice)(21))
    """)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "42"


def test_py_pde_solves_in_the_same_process_as_dcw():
    res = _run("""
        import dcw, pde
        grid = pde.CartesianGrid([[0, 1]], 16, periodic=True)
        state = pde.ScalarField.from_expression(grid, "sin(2 * pi * x)")
        result = pde.DiffusionPDE(diffusivity=0.01).solve(state, t_range=0.01, dt=1e-3, backend="numba",
                                                           tracker=None)
        print(f"{result.data.max() / state.data.max():.8f}")
    """)
    assert res.returncode == 0, res.stderr
    # the mode's decay exp(-D k^2 t), k = 2 pi, within 1e-3 (the discrete Laplacian's k^2 differs by 1.4 %)
    import math
    assert abs(float(res.stdout.strip()) - math.exp(-0.01 * (2 * math.pi) ** 2 * 0.01)) < 1e-3
