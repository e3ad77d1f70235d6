"""The compiled CSV float formatter parses back to the identical float64, and is short."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from qtrhlog.io.csv_format import format_rows


def fields(values: np.ndarray) -> list[str]:
    text = format_rows(np.zeros(values.size, dtype=np.int64), values.reshape(-1, 1))
    assert text is not None
    return [line.split(",")[1] for line in text.decode().splitlines()]


@settings(max_examples=300, deadline=None)
@given(st.lists(st.floats(width=64, allow_subnormal=False, min_value=-1e280, max_value=1e280), min_size=1))
def test_every_value_parses_back_bit_identical(xs: list[float]) -> None:
    x = np.array(xs)
    x = x[(x == 0) | (np.abs(x) >= 1e-280)]
    for v, f in zip(x, fields(x), strict=True):
        y = float(f)
        assert y == v and np.signbit(y) == np.signbit(v), (repr(v), f)


def test_random_bit_patterns_and_edges(rng) -> None:
    # 200 k random bit patterns cover every exponent; plus powers of two and ten and their
    # neighbours, where the rounding interval is asymmetric or log10 is off by one.
    x = rng.integers(0, 2**63, 200_000, dtype=np.int64).view(np.float64)
    p2, p10 = 2.0 ** np.arange(-900, 900), 10.0 ** np.arange(-279, 280)
    x = np.concatenate([x, -x[:1000], p2, p10, np.nextafter(p2, 0), np.nextafter(p10, np.inf)])
    x = x[np.isfinite(x) & (np.abs(x) >= 1e-280) & (np.abs(x) <= 1e280)]
    back = np.array([float(f) for f in fields(x)])
    np.testing.assert_array_equal(back.view(np.int64), x.view(np.int64))


def test_short_forms_special_values_and_time() -> None:
    x = np.array([0.0, -0.0, 1.0, 9.81, 0.1, 1 / 3, 1e-6, 0.00001, 123456.0, 1e17, np.inf, -np.inf, np.nan])
    assert fields(x) == [
        "0", "-0.0", "1", "9.81", "0.1", "0.3333333333333333", "1e-06", "0.00001", "123456", "1e+17",
        "inf", "-inf", "",
    ]  # fmt: skip
    text = format_rows(np.array([-1_500_000_000, 1_700_000_000_123_456_789]), np.zeros((2, 0)))
    assert text == b"-1.500000000\n1700000000.123456789\n"


def test_out_of_range_values_are_declined_for_the_repr_fallback() -> None:
    assert format_rows(np.zeros(1, dtype=np.int64), np.array([[5e-324]])) is None
    assert format_rows(np.zeros(1, dtype=np.int64), np.array([[1.7e308]])) is None
