"""The compiled parser of a dump's data block: decimal text to float64, correctly rounded, fast.

A dump's values are decimal numbers (the project's scenes write ``%.17g``, LIGGGHTS' default is
``%g``). Every value comes out bit for bit as C's ``strtod`` (and Python's ``float()``) gives it,
which round correctly, but ``strtod`` costs ~100-300 ns a value; this parser takes the common
case itself and calls ``strtod`` only where it cannot prove its own result right.

How a token ``[sign] digits [. digits] [(e|E) [sign] digits]`` becomes a double:

* its significant digits, at most :data:`MAX_DIGITS`, as an exact integer m, and a decimal
  exponent q, so that the value is m·10^q exactly;
* **Clinger's fast path**: if m < 2^53 and |q| ≤ 22, m and 10^|q| are exact doubles and one IEEE
  multiplication or division rounds m·10^q correctly (this covers ``%g``'s six digits);
* otherwise a **double-double product**: m = m_hi + m_lo exactly, 10^q = p_hi + p_lo to 2^-106
  (the table :func:`powers_of_ten`, made with exact rational arithmetic), h + l = m_hi·p_hi
  exactly (Dekker's TwoProduct; the compiled code has no fused multiply-add, LLVM does not contract
  without fast-math flags), l += m_hi·p_lo + m_lo·p_hi. Then s = fl(h + l) and r = (h + l) − s
  exactly (Fast2Sum). The exact value is s + r + δ with |δ| ≤ 2^-100·|s| (a bound with margin
  over the ~4·2^-106 the products' roundings can add), so s is m·10^q correctly rounded when
  |r| + 2^-100·|s| < ulp(s)/2: no rounding boundary lies between the computed and the exact value;
* anything else — more digits, a value within that margin of a tie, s a power of two (whose
  lower neighbour is half as far), |s| outside [1e-280, 1e290] (where the splitting could
  overflow or the low parts lose bits to underflow), ``nan``, ``inf``, hexadecimal — goes to
  ``strtod``, whose end pointer also says whether the token was a number at all.

The test pins it bit for bit against ``float()`` over millions of values of every format, and
counts that the fallback is rare for ``%.17g``.
"""
from __future__ import annotations

import ctypes
import ctypes.util
import math
from fractions import Fraction

import numba
import numpy as np

#: Significant digits held exactly (10^18 < 2^63: the int64 m and m − m_hi stay exact).
MAX_DIGITS = 18
#: Decimal exponents of the double-double table.
Q_MIN, Q_MAX = -330, 310
#: Relative error bound of the double-double product, with margin (see the module doc).
EPS_DD = 2.0 ** -100
OK, NOT_A_NUMBER, ROW_LENGTH, SHORT = 0, 1, 2, 3


def powers_of_ten() -> tuple[np.ndarray, np.ndarray]:
    """(p_hi, p_lo) for q = Q_MIN … Q_MAX: p_hi = fl(10^q), p_lo = fl(10^q − p_hi), both from exact
    fractions (Python's float(Fraction) rounds correctly); 0 where 10^q is outside the doubles."""
    hi = np.zeros(Q_MAX - Q_MIN + 1)
    lo = np.zeros_like(hi)
    for k, q in enumerate(range(Q_MIN, Q_MAX + 1)):
        exact = Fraction(10) ** q
        try:
            h = float(exact)
        except OverflowError:
            continue
        hi[k] = h
        lo[k] = float(exact - Fraction(h)) if h != 0.0 else 0.0
    return hi, lo


def _strtod():
    """C's strtod, callable from the compiled loop (by pointer)."""
    libc = ctypes.CDLL(ctypes.util.find_library("c") or None)
    fn = libc.strtod
    fn.restype = ctypes.c_double
    fn.argtypes = [ctypes.c_void_p, ctypes.c_void_p]
    return fn


_SPLIT = 134217729.0  # 2^27 + 1: Dekker's splitting constant for 53-bit doubles


@numba.njit(cache=True, nogil=True, inline="always")
def _two_product(a, b):
    """(h, l) with h = fl(a·b) and h + l = a·b exactly (Dekker, no FMA)."""
    h = a * b
    c = _SPLIT * a
    a_hi = c - (c - a)
    a_lo = a - a_hi
    c = _SPLIT * b
    b_hi = c - (c - b)
    b_lo = b - b_hi
    l = ((a_hi * b_hi - h) + a_hi * b_lo + a_lo * b_hi) + a_lo * b_lo
    return h, l


@numba.njit(cache=True, nogil=True, inline="always")
def _is_space(b):
    return b == 32 or b == 10 or b == 9 or b == 13


@numba.njit(cache=True, nogil=True, inline="always")
def _digit_run(buf, i, n, m, nd, digits, long, q, per_digit):
    """Take the run of decimal digits at buf[i:] into the exact integer m (leading zeros not
    counted as significant, digits beyond MAX_DIGITS flag ``long``); q falls by ``per_digit`` for
    each digit (1 after the decimal point). Returns (i, m, nd, digits, long, q)."""
    while i < n:
        d = np.int64(buf[i]) - 48
        if d < 0 or d > 9:
            break
        digits += 1
        if nd > 0 or d != 0:
            if nd >= MAX_DIGITS:
                long = True
            else:
                m = m * 10 + d
                nd += 1
        q -= per_digit
        i += 1
    return i, m, nd, digits, long, q


@numba.njit(cache=True, nogil=True)
def decimal_value(buf, i, n, p_hi, p_lo, exact):
    """(ok, value, end) of the token at buf[i:]: end is where its characters stop (a separator, or
    n at the end of the buffer). ok is False where the value is not proven correctly rounded or the
    token is not a plain decimal (the caller then asks strtod)."""
    neg = False
    if buf[i] == 45:  # '-'
        neg = True
        i += 1
    elif buf[i] == 43:  # '+'
        i += 1
    # m: the significant digits as an exact integer (nd of them); q: the decimal exponent of its
    # last digit; long: more significant digits than m holds
    i, m, nd, digits, long, q = _digit_run(buf, i, n, np.int64(0), 0, 0, False, 0, 0)
    if i < n and buf[i] == 46:  # '.': each fraction digit lowers the exponent by one
        i, m, nd, digits, long, q = _digit_run(buf, i + 1, n, m, nd, digits, long, q, 1)
    if i < n and (buf[i] == 101 or buf[i] == 69):  # 'e' 'E'
        i += 1
        eneg = False
        if i < n and buf[i] == 45:
            eneg = True
            i += 1
        elif i < n and buf[i] == 43:
            i += 1
        e = 0
        edigits = 0
        while i < n:
            d = np.int64(buf[i]) - 48
            if d < 0 or d > 9:
                break
            if e < 100000:
                e = e * 10 + d
            edigits += 1
            i += 1
        if edigits == 0:
            return False, 0.0, i
        q += -e if eneg else e
    if long or digits == 0 or (i < n and not _is_space(buf[i])):
        return False, 0.0, i
    if m == 0:
        return True, -0.0 if neg else 0.0, i
    if m < 9007199254740992 and -22 <= q <= 22:  # Clinger: both factors exact, one rounding
        v = m * exact[q] if q >= 0 else m / exact[-q]
        return True, -v if neg else v, i
    if q < Q_MIN or q > Q_MAX:
        return False, 0.0, i
    k = q - Q_MIN
    ph = p_hi[k]
    if ph == 0.0:
        return False, 0.0, i
    mh = float(m)
    ml = float(m - np.int64(mh))
    h, l = _two_product(mh, ph)
    l += mh * p_lo[k] + ml * ph
    s = h + l
    r = l - (s - h)
    a = abs(s)
    if not (1e-280 <= a <= 1e290):
        return False, 0.0, i
    frac, ex = math.frexp(a)
    if frac == 0.5:  # a power of two: its lower neighbour is half as far
        return False, 0.0, i
    if abs(r) + EPS_DD * a >= math.ldexp(1.0, ex - 54):  # within the margin of a rounding boundary
        return False, 0.0, i
    return True, -s if neg else s, i


@numba.njit(cache=True, nogil=True)
def parse(buf, start, n_rows, n_cols, keep, out, strtod, p_hi, p_lo, exact):
    """Parse n_rows lines of n_cols numbers from buf[start:] into out (n_rows, sum(keep)); the
    columns with keep False are stepped over unconverted. The row structure (the same number of
    values on every line) is checked as it goes. Returns (status, row, byte offset after the last
    row); status SHORT: the buffer ended inside row ``row``, and the offset is where that row
    starts (the caller fetches more and resumes there: a value cut by the end of the read-ahead is
    read again whole)."""
    end = np.zeros(1, dtype=np.int64)
    base = buf.ctypes.data
    n = buf.size
    i = start
    for r in range(n_rows):
        c = 0
        k = 0
        row_start = i
        while True:
            while i < n and (buf[i] == 32 or buf[i] == 9 or buf[i] == 13):
                i += 1
            if i >= n:
                return SHORT, r, row_start
            if buf[i] == 10:
                i += 1
                break
            if c >= n_cols:
                return ROW_LENGTH, r, i
            if keep[c]:
                ok, v, t = decimal_value(buf, i, n, p_hi, p_lo, exact)
                if t >= n:
                    return SHORT, r, row_start
                if not ok:
                    while t < n and not _is_space(buf[t]):
                        t += 1
                    if t >= n:
                        return SHORT, r, row_start
                    v = strtod(base + i, end.ctypes.data)
                    if end[0] - base != t:
                        return NOT_A_NUMBER, r, i
                out[r, k] = v
                k += 1
            else:
                t = i
                while t < n and not _is_space(buf[t]):
                    t += 1
                if t >= n:
                    return SHORT, r, row_start
            i = t
            c += 1
        if c != n_cols:
            return ROW_LENGTH, r, i
    return OK, n_rows, i


# Built once, when the module is first imported: the import system makes that once per process
# and thread-safe (cases run side by side in threads read dumps at once).
P_HI, P_LO = powers_of_ten()
EXACT = np.array([10.0 ** k for k in range(23)])  # 10^0 … 10^22: exact doubles
STRTOD = _strtod()


def parse_rows(buf, start, n_rows, n_cols, keep, out):
    """:func:`parse` with this module's tables and strtod."""
    return parse(buf, start, n_rows, n_cols, keep, out, STRTOD, P_HI, P_LO, EXACT)
