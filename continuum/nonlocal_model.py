"""The nonlocal momentum balance (22) for delta = 1 on periodic fields, by its exact Fourier symbol.

For delta = 1 the pair force is linear in Dv = v(x + y) - v(x) and the mean-field acceleration is

    a(x) = kappa Int_{|y| <= d} M(y) (v(x + y) - v(x)) dy,   M = c_n(s) yhat yhat + c_t(s) (I - yhat yhat),

kappa = n/m (1/(kg m^3)), c_n, c_t (N s/m) from the force law (``continuum.forcelaw``), the elastic
and chi terms dropping out for a uniform medium (odd in y). A Fourier mode v = v_hat e^{i k.x} of
a field that is uniform along the remaining directions of 3D space therefore obeys
v_hat' = -Sigma(k) v_hat with the tensor symbol

    Sigma(k) = kappa [M_hat(0) - M_hat(k)] = sigma_L(|k|) khat khat + sigma_T(|k|) (I - khat khat),
    sigma_L(k) = kappa [A(0) - A(k)],  A(k) = 2 pi Int s^2 [c_n I2(ks) + c_t (I0 - I2)(ks)] ds,
    sigma_T(k) = kappa [B(0) - B(k)],  B(k) = 2 pi Int s^2 [c_n (I0 - I2)/2 + c_t (I0 + I2)/2] ds,

with I0(z) = Int_{-1}^{1} e^{i z mu} d mu = 2 j0(z), I2(z) = Int mu^2 e^{i z mu} d mu = 2 (j0 - 2 j1/z)(z)
(the radial Fourier transform of the kernel tensor, exact; the s-integral by adaptive quadrature).
Expanding for small k gives sigma_T = nu k^2 + O(k^4) and sigma_L = (nu + lam) k^2 + O(k^4) with the
consistent nu, lam of ``continuum.kernel.closed_form`` (tested), so the table of sigma(k) against
nu k^2 shows where the local model (27) departs from (22). The nonlocal operator is bounded
(sigma <= 2 kappa max(A(0), B(0))), hence not stiff: explicit steps with the step limited by the
largest sigma on the grid. This builds the symbol from the exact transform rather than by an FFT
of kernel samples on the grid, which would add an aliasing/sampling error of its own.
"""
from __future__ import annotations

import math

import numpy as np
from scipy import integrate, special


def _i0_i2(z):
    z = np.asarray(z, dtype=float)
    small = np.abs(z) < 1e-3
    zs = np.where(small, 1.0, z)
    j0 = np.where(small, 1.0 - z**2 / 6.0, special.spherical_jn(0, zs))
    j1_z = np.where(small, 1.0 / 3.0 - z**2 / 30.0, special.spherical_jn(1, zs) / zs)
    return 2.0 * j0, 2.0 * (j0 - 2.0 * j1_z)


def decay_rates(law, kappa: float, wavenumbers) -> tuple[np.ndarray, np.ndarray]:
    """(sigma_L, sigma_T) (1/s) of (22), delta = 1, for the wavenumbers |k| (1/m)."""
    k = np.atleast_1d(np.asarray(wavenumbers, dtype=float))
    kk = np.concatenate([[0.0], k])

    def integrand(s):
        i0, i2 = _i0_i2(kk * s)
        cn, ct = float(law.c_n(s)), float(law.c_t(s))
        a = s * s * (cn * i2 + ct * (i0 - i2))
        b = s * s * (cn * 0.5 * (i0 - i2) + ct * 0.5 * (i0 + i2))
        return np.concatenate([a, b])

    val, _ = integrate.quad_vec(integrand, 0.0, law.support, epsabs=0.0, epsrel=1e-11, limit=400)
    val *= 2.0 * math.pi * kappa
    n = len(kk)
    A, B = val[:n], val[n:]
    return A[0] - A[1:], B[0] - B[1:]


def symbol_2d(law, kappa: float, nx: int, ny: int, width: float, height: float):
    """Sigma(k) on the FFT grid of an (nx, ny) periodic field: array (2, 2, nx, ny) (1/s)."""
    kx = 2 * np.pi * np.fft.fftfreq(nx, width / nx)
    ky = 2 * np.pi * np.fft.fftfreq(ny, height / ny)
    KX, KY = np.meshgrid(kx, ky, indexing="ij")
    kmag = np.hypot(KX, KY)
    uniq, inv = np.unique(np.round(kmag, 12), return_inverse=True)
    sl, st = decay_rates(law, kappa, uniq)
    sl, st = sl[inv].reshape(kmag.shape), st[inv].reshape(kmag.shape)
    with np.errstate(invalid="ignore", divide="ignore"):
        hx, hy = np.where(kmag > 0, KX / kmag, 0.0), np.where(kmag > 0, KY / kmag, 0.0)
    S = np.empty((2, 2, nx, ny))
    S[0, 0] = sl * hx * hx + st * (1 - hx * hx)
    S[1, 1] = sl * hy * hy + st * (1 - hy * hy)
    S[0, 1] = S[1, 0] = (sl - st) * hx * hy
    return S


class NonlocalSystem:
    """v_t = -Sigma * v on a periodic (1D: shape (2, n), components (parallel to x, transverse);
    2D: shape (2, nx, ny)) grid, for ``continuum.integrators.integrate`` (explicit integrators)."""

    def __init__(self, law, kappa: float, shape: tuple, lengths: tuple):
        self.shape = shape
        if len(shape) == 2:  # 1D: (2, n)
            n, L = shape[1], lengths[0]
            k = np.abs(2 * np.pi * np.fft.rfftfreq(n, L / n))
            sl, st = decay_rates(law, kappa, k)
            self.sym = np.stack([sl, st])
            self.cell = L / n
        else:
            self.sym = symbol_2d(law, kappa, shape[1], shape[2], *lengths)
            self.cell = lengths[0] * lengths[1] / (shape[1] * shape[2])
        self.radius = float(np.max(np.abs(self.sym)) * (1 if len(shape) == 2 else 2))

    def rate(self, t, u):
        if u.ndim == 2:
            return -np.fft.irfft(self.sym * np.fft.rfft(u, axis=-1), n=u.shape[-1], axis=-1)
        uh = np.fft.fft2(u, axes=(-2, -1))
        return -np.real(np.fft.ifft2(np.einsum("ijxy,jxy->ixy", self.sym, uh), axes=(-2, -1)))

    def stage(self, out, c0, u0, c1, u, t, dt):
        out[:] = c0 * u0 + c1 * (u + dt * self.rate(t, u))

    def imex_split(self):  # pragma: no cover - refused by the problem before
        raise NotImplementedError

    def flat(self, u):
        return u.ravel()

    def unflat(self, x, out):
        out[:] = x.reshape(out.shape)

    def norm(self, u):
        return float(np.sqrt(np.sum(u * u) * self.cell))

    def forcing_norm(self, t):
        return 0.0
