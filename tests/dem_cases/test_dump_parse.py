"""The compiled decimal parser of dump blocks: bit for bit Python's float() (which rounds correctly)
over every format a dump is written in, the hard cases (ties, powers of two, subnormals, the ends
of the range, more digits than the fast path holds), and the fast path taken where it should be (a
parser that always handed over to strtod would pass the first tests and fail the last)."""
from __future__ import annotations

import numpy as np
import pytest

from dem_cases import dump_parse as dp


def _parse(tokens: list[str], n_cols: int = 1) -> np.ndarray:
    rows = [" ".join(tokens[i:i + n_cols]) for i in range(0, len(tokens), n_cols)]
    buf = np.frombuffer(("\n".join(rows) + "\n").encode(), dtype=np.uint8)
    out = np.empty((len(rows), n_cols))
    status, row, _ = dp.parse_rows(buf, 0, len(rows), n_cols, np.ones(n_cols, dtype=np.bool_), out)
    assert status == dp.OK, (status, row, rows[row] if row < len(rows) else None)
    return out.ravel()


def _same_bits(tokens: list[str], n_cols: int = 1):
    got = _parse(tokens, n_cols)
    want = np.array([float(t) for t in tokens])
    bad = np.flatnonzero(got.view(np.int64) != want.view(np.int64))
    assert bad.size == 0, [(tokens[i], got[i], want[i]) for i in bad[:5]]


def _values(rng, n):
    bits = rng.integers(0, 2 ** 63, n, dtype=np.int64).view(np.float64)
    bits = bits[np.isfinite(bits)]
    return {
        "positions": rng.uniform(0.0, 0.05, n),
        "velocities": rng.normal(0.0, 0.1, n),
        "forces": rng.normal(0.0, 1e-3, n) * 10.0 ** rng.integers(-12, 3, n),
        "wide": np.exp(rng.uniform(-700.0, 700.0, n)) * rng.choice([-1.0, 1.0], n),
        "any bits": bits * rng.choice([-1.0, 1.0], bits.size),
    }


@pytest.mark.parametrize("fmt", ["%.17g", "%.16g", "%.15g", "%g", "%.6e", "%.10f", "repr"])
def test_every_format_bit_for_bit(fmt):
    rng = np.random.default_rng(11)
    for name, vals in _values(rng, 40_000).items():
        vals = vals[np.isfinite(vals)]
        tokens = [repr(float(v)) if fmt == "repr" else fmt % v for v in vals]
        tokens = tokens[: len(tokens) // 8 * 8]
        _same_bits(tokens, n_cols=8)


def test_the_hard_cases_bit_for_bit():
    tokens = [
        # ties around 2^53 (odd integers: exactly halfway between two doubles, ties to even)
        "9007199254740993", "9007199254740995", "-9007199254740997", "18014398509481987",
        # the nearest decimals of 17 digits to halfway points of 0.1's neighbours
        "0.10000000000000000555", "0.1000000000000000055511151231257827", "0.30000000000000004",
        # powers of two and their neighbours
        "4503599627370496", "4503599627370497", "1.1102230246251565e-16", "2.2204460492503131e-16",
        # the ends of the range, subnormals, zeros
        "1.7976931348623157e308", "1.7976931348623158e308", "2.2250738585072014e-308", "2.2250738585072011e-308",
        "4.9406564584124654e-324", "5e-324", "1e-310", "-0", "0.000", "-0.0e5", "+0.5", "1e290", "1e-280",
        "9.9999999999999999e289", "1.0000000000000001e-280",
        # more digits than the exact integer holds, leading and trailing zeros, no integer or fraction
        "3.14159265358979323846264338327950288", "0.000000000000000000000000000000123456789012345678",
        "1234567890123456789012345678901234567890", "1.500000000000000000000000", "007.25", ".5", "5.", "1E5",
        "1e+005", "-1.25E-07", "12345678901234567", "123456789012345678", "1234567890123456789",
        # what strtod reads besides plain decimals
        "inf", "-inf", "nan", "0x1.8p1",
    ]
    got = _parse(tokens)
    want = np.array([float.fromhex(t) if t.startswith("0x") else float(t) for t in tokens])
    same = (got.view(np.int64) == want.view(np.int64)) | (np.isnan(got) & np.isnan(want))
    assert same.all(), [(t, g, w) for t, g, w, s in zip(tokens, got, want, same) if not s]


@pytest.mark.parametrize("token", ["1e", "e5", ".", "-", "1.2.3", "1e5x", "--1", "0x", "1,5"])
def test_a_token_that_is_not_a_number_is_refused(token):
    buf = np.frombuffer(f"1 {token}\n".encode(), dtype=np.uint8)
    out = np.empty((1, 2))
    status, row, at = dp.parse_rows(buf, 0, 1, 2, np.ones(2, dtype=np.bool_), out)
    assert (status, row, at) == (dp.NOT_A_NUMBER, 0, 2)


def test_the_fast_path_takes_the_dumps_values_itself():
    """Every %.17g value in [1e-280, 1e290] bar a rare few (within 2^-100 of a rounding boundary, or
    a power of two) is proven by the parser itself, not handed to strtod; outside that range all
    are handed over (the splitting could overflow, the low parts underflow)."""
    rng = np.random.default_rng(3)
    for name, v in _values(rng, 20_000).items():
        v = v[np.isfinite(v) & (v != 0)]
        taken = []
        for x in v:
            buf = np.frombuffer(("%.17g " % x).encode(), dtype=np.uint8)
            taken.append(dp.decimal_value(buf, 0, buf.size, dp.P_HI, dp.P_LO, dp.EXACT)[0])
        taken = np.array(taken)
        inside = (np.abs(v) >= 1e-280) & (np.abs(v) <= 1e290)
        assert inside.sum() > 1000, name
        assert taken[inside].mean() > 0.9999, (name, taken[inside].mean())
        assert not taken[~inside].any(), name
