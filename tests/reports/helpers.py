"""Shared checks of the fit tests: recovery within 3 standard errors and a coverage check."""
import numpy as np


def coverage(fit_once, truth, names, n_draws=200, seed=12345):
    """Repeat a noisy fit ``n_draws`` times (fixed seed).

    ``fit_once(rng)`` returns a meaningful FitResult. Returns, per parameter, (scatter/mean_se,
    fraction of draws with |value - truth| <= 1 se, worst |value - truth|/se).
    """
    rng = np.random.default_rng(seed)
    vals, errs = [], []
    for _ in range(n_draws):
        fit = fit_once(rng)
        assert fit.meaningful, fit.reason
        vals.append([fit.value(n) for n in names])
        errs.append([fit.error(n) for n in names])
    vals, errs, truth = np.array(vals), np.array(errs), np.asarray(truth, dtype=float)
    ratio = vals.std(axis=0, ddof=1) / errs.mean(axis=0)
    pulls = np.abs(vals - truth) / errs
    return ratio, np.mean(pulls <= 1.0, axis=0), pulls.max(axis=0)


def assert_coverage(ratio, within_1se, worst, n_draws=200):
    """Bands of 3.5 sigma of the statistics themselves: the sample std scatters by 1/sqrt(2n), the
    1-se fraction by sqrt(0.683 * 0.317/n) (n = 200: 5% and 3.3 points)."""
    assert np.all(np.abs(ratio - 1.0) < 3.5 / np.sqrt(2 * n_draws)), ratio
    assert np.all(np.abs(within_1se - 0.683) < 3.5 * np.sqrt(0.683 * 0.317 / n_draws)), within_1se
    assert np.all(worst < 5.0), worst
