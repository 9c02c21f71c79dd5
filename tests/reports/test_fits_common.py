"""The least-squares core, the delta method, seed combination and the unit scales."""
import math

import numpy as np
import scipy.stats
import pytest

from reports.errors import ReportInputError
from reports.fits.common import (combine_seeds, derive, least_squares, linear_least_squares, not_meaningful)
from reports.fits.units import container_scales, dimensions, fit_in_scales
from tests.reports.helpers import assert_coverage, coverage

X = np.linspace(0.0, 1.0, 40)
DESIGN = np.column_stack([np.ones_like(X), X, X * X])
TRUE = np.array([0.3, -1.2, 2.5])


def test_linear_exact_without_noise():
    fit = linear_least_squares(DESIGN, DESIGN @ TRUE, ("c0", "c1", "c2"), ("m", "m", "m"))
    assert fit.meaningful
    np.testing.assert_allclose(fit.values, TRUE, rtol=0, atol=1e-12)
    assert fit.dof == 37 and fit.n_points == 40


def test_linear_coverage_absolute_sigma():
    sigma = 0.05 * (1 + X)  # heteroscedastic, as CG bins with different counts

    def once(rng):
        y = DESIGN @ TRUE + sigma * rng.normal(size=X.size)
        return linear_least_squares(DESIGN, y, ("c0", "c1", "c2"), ("", "", ""), sigma=sigma)

    assert_coverage(*coverage(once, TRUE, ("c0", "c1", "c2")))


def test_unit_weights_scale_by_scatter():
    def once(rng):
        y = DESIGN @ TRUE + 0.02 * rng.normal(size=X.size)
        return linear_least_squares(DESIGN, y, ("c0", "c1", "c2"), ("", "", ""))

    assert_coverage(*coverage(once, TRUE, ("c0", "c1", "c2")))


def test_nonlinear_exact_and_chi2():
    model = lambda x, q: q[0] * np.exp(-q[1] * x)  # noqa: E731
    jac = lambda x, q: np.column_stack([np.exp(-q[1] * x), -x * q[0] * np.exp(-q[1] * x)])  # noqa: E731
    y = model(X, [2.0, 3.0])
    fit = least_squares(model, jac, X, y, [1.0, 1.0], ("A", "rate_1_s"), ("", "1/s"), sigma=np.full(40, 0.1))
    np.testing.assert_allclose(fit.values, [2.0, 3.0], atol=1e-10)
    assert fit.chi2 < 1e-20 and fit.p_value == pytest.approx(1.0)
    fd = least_squares(model, None, X, y, [1.0, 1.0], ("A", "rate_1_s"), ("", "1/s"))
    np.testing.assert_allclose(fd.values, [2.0, 3.0], atol=1e-8)


@pytest.mark.parametrize("case, why", [
    ("nan", "NaN"), ("few", "too few points"), ("singular", "singular design"), ("unsteady", "not steady")])
def test_not_meaningful_paths(case, why):
    y = DESIGN @ TRUE
    design, kw = DESIGN, {}
    if case == "nan":
        y = y.copy()
        y[3] = np.nan
    elif case == "few":
        design, y = DESIGN[:3], y[:3]
    elif case == "singular":
        design = np.column_stack([X, 2 * X, X * X])
    else:
        kw["steady"] = False
    fit = linear_least_squares(design, y, ("a", "b", "c"), ("", "", ""), **kw)
    assert not fit.meaningful and why in fit.reason
    assert np.all(np.isnan(fit.values))
    js = fit.to_json()
    assert all(p["value"] is None for p in js["parameters"].values()) and js["reason"] == fit.reason


def test_bad_input_names_argument():
    with pytest.raises(ReportInputError, match="sigma"):
        linear_least_squares(DESIGN, DESIGN @ TRUE, ("a", "b", "c"), ("", "", ""), sigma=-np.ones(40))
    with pytest.raises(ReportInputError, match="sigma: length 3"):
        linear_least_squares(DESIGN, DESIGN @ TRUE, ("a", "b", "c"), ("", "", ""), sigma=np.ones(3))
    with pytest.raises(ReportInputError, match="design"):
        linear_least_squares(DESIGN[:5], DESIGN @ TRUE, ("a", "b", "c"), ("", "", ""))


def test_derive_delta_method_against_monte_carlo():
    sigma = np.full(40, 0.05)
    rng = np.random.default_rng(7)
    fits = [linear_least_squares(DESIGN, DESIGN @ TRUE + sigma * rng.normal(size=40), ("a", "b", "c"), ("", "", ""),
                                 sigma=sigma) for _ in range(300)]
    ratios = [derive(f, lambda q: np.array([q[1] / q[2]]), lambda q: np.array([[0, 1 / q[2], -q[1] / q[2] ** 2]]),
                     ("ratio",), ("",)) for f in fits]
    vals = np.array([r.value("ratio") for r in ratios])
    se = np.mean([r.error("ratio") for r in ratios])
    assert vals.std(ddof=1) / se == pytest.approx(1.0, abs=0.15)
    bad = derive(not_meaningful("m", ("a",), ("",), 3, "because"), lambda q: q, lambda q: np.eye(1), ("x",), ("",))
    assert not bad.meaningful and bad.reason == "because"


def test_combine_seeds():
    rng = np.random.default_rng(3)
    sigma = np.full(40, 0.05)
    fits = [linear_least_squares(DESIGN, DESIGN @ TRUE + sigma * rng.normal(size=40), ("a", "b", "c"), ("", "", ""),
                                 sigma=sigma) for _ in range(8)]
    fits.append(not_meaningful("m", ("a", "b", "c"), ("", "", ""), 40, "flow stopped"))
    comb = combine_seeds(fits, ("b",))
    assert comb.n_seeds == 9 and comb.n_meaningful == 8 and comb.excluded == ("seed 8: flow stopped",)
    vals = np.array([f.value("b") for f in fits[:8]])
    assert comb.mean[0] == pytest.approx(vals.mean())
    assert comb.se_seeds[0] == pytest.approx(vals.std(ddof=1) / math.sqrt(8))
    assert comb.se_propagated[0] == pytest.approx(fits[0].error("b") / math.sqrt(8))
    t7 = scipy.stats.t.ppf(scipy.stats.norm.cdf(1.0), 7)  # Student's t, one standard error, 7 dof
    assert 1.07 < t7 < 1.09 and comb.t_factor == pytest.approx(t7, rel=1e-12)
    assert comb.stderr[0] == pytest.approx(max(t7 * comb.se_seeds[0], comb.se_propagated[0]), rel=1e-12)
    assert 0.4 < comb.scatter_ratio[0] < 1.7
    one = combine_seeds(fits[:1])
    assert np.isnan(one.se_seeds).all() and np.allclose(one.stderr, fits[0].stderr)
    none = combine_seeds(fits[8:])
    assert not none.meaningful and none.to_json()["parameters"]["a"]["mean"] is None
    with pytest.raises(ReportInputError):
        combine_seeds([])


def test_units():
    assert dimensions("m^2/s") == (2.0, -1.0, 0.0)
    assert dimensions("1/(m s)") == (-1.0, -1.0, 0.0)
    assert dimensions("kg/m^3") == (-3.0, 0.0, 1.0)
    d, g = 0.002, 9.81
    sc = container_scales(d, g)
    nu = 1e-3
    assert sc.convert(nu, "m^2/s") == pytest.approx(nu / (d * math.sqrt(g * d)))
    assert sc.convert(0.1, "1/s") == pytest.approx(0.1 * math.sqrt(d / g))
    fit = linear_least_squares(DESIGN, DESIGN @ TRUE, ("nu_m2_s", "b", "c"), ("m^2/s", "m/s", "1/s"))
    out = fit_in_scales(fit, container_scales(0.1, g))
    assert out["b"]["value"] == pytest.approx(TRUE[1] / math.sqrt(0.1 * g))
    with pytest.raises(ReportInputError, match="mass"):
        sc.factor("Pa")
    with pytest.raises(ReportInputError, match="width_m"):
        container_scales(-1.0)
    with pytest.raises(ReportInputError, match="furlong"):
        dimensions("furlong/s")


def test_compare_to_reference():
    from reports.fits.common import compare_to_reference

    a = compare_to_reference(1.1e-3, 0.05e-3, 1.0e-3, label="nu", unit="m^2/s")
    assert a.ratio == pytest.approx(1.1) and a.n_sigma == pytest.approx(2.0) and a.agrees
    assert a.ratio_se == pytest.approx(1.1 * 0.05 / 1.1)
    b = compare_to_reference(1.3e-3, 0.05e-3, 1.0e-3, 0.05e-3, label="nu", unit="m^2/s")
    assert not b.agrees and b.n_sigma == pytest.approx(0.3 / math.hypot(0.05, 0.05)) and "higher" in b.sentence
    c = compare_to_reference(math.nan, math.nan, 1e-3, label="nu", unit="m^2/s", reason="flow stopped")
    assert not c.meaningful and c.agrees is None and "flow stopped" in c.sentence
    with pytest.raises(ReportInputError, match="stderr"):
        compare_to_reference(1.0, -1.0, 1.0)
