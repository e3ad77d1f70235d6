"""Hypothesis strategies and helpers for random FlightLogs (shared by the io round-trip tests)."""

from __future__ import annotations

import numpy as np
from hypothesis import strategies as st

from qtrhlog.records import (
    AttitudeStream,
    FlightLog,
    ImuStream,
    MagStream,
    MotorStream,
    ThermopileStream,
    TruthStream,
)

# Any float64 a sensor could report, including extremes, subnormals and infinities (NaN is
# placed deliberately below, because an all-NaN row is "no sample" in a one-file CSV).
values = st.floats(allow_nan=False, allow_infinity=True, width=64)
finite = st.floats(allow_nan=False, allow_infinity=False, width=64)
# Angles: unwrapping (FlightLog.to_table) needs them finite and of physical size.
angles = st.floats(-100.0, 100.0, width=64)
text = st.text(st.characters(codec="utf-8", exclude_categories=("Cs",)), max_size=12)


@st.composite
def times(draw, n: int) -> np.ndarray:
    """Strictly increasing int64 ns, from negative stamps up to a Unix-epoch-scale start."""
    t0 = draw(st.one_of(st.integers(-(10**12), 10**12), st.integers(10**18, 2 * 10**18)))
    steps = draw(st.lists(st.integers(1, 10**9), min_size=n - 1, max_size=n - 1))
    return np.concatenate([[t0], t0 + np.cumsum(np.asarray(steps, dtype=np.int64))]).astype(np.int64)


def block(draw, n: int, k: int, elements=values) -> np.ndarray:
    return np.asarray(draw(st.lists(elements, min_size=n * k, max_size=n * k)), dtype=np.float64).reshape(
        n, k
    )


def with_nan_column(draw, v: np.ndarray, keep: int = 0) -> np.ndarray:
    """Put NaN in some cells of columns other than ``keep`` (rows keep one finite value)."""
    v = v.copy()
    mask = block(draw, v.shape[0], v.shape[1], st.booleans()).astype(bool)
    mask[:, keep] = False
    v[mask] = np.nan
    return v


@st.composite
def flight_logs(draw, shared_time_base: bool) -> FlightLog:
    """Random FlightLogs. With ``shared_time_base`` every other stream samples a contiguous run of the
    IMU timestamps (what a one-file CSV can hold exactly); otherwise each has its own times."""
    n = draw(st.integers(2, 12))
    t = draw(times(n))
    imu = ImuStream(t, block(draw, n, 3), block(draw, n, 3))

    def stream_times() -> np.ndarray:
        if shared_time_base:
            i0 = draw(st.integers(0, n - 1))
            i1 = draw(st.integers(i0 + 1, n))
            return t[i0:i1]
        return draw(times(draw(st.integers(1, 8))))

    kw: dict = {}
    if draw(st.booleans()):
        tm = stream_times()
        kw["mag"] = MagStream(tm, block(draw, tm.size, 3, finite) * 1e-6)
    if draw(st.booleans()):
        tr = stream_times()
        kw["reference"] = AttitudeStream(
            tr, with_nan_column(draw, block(draw, tr.size, 3, angles)), source=draw(text)
        )
    if draw(st.booleans()):
        tp = stream_times()
        e = np.column_stack([block(draw, tp.size, 2, angles), np.full(tp.size, np.nan)])
        kw["thermopile"] = ThermopileStream(tp, e, source=draw(text))
    if draw(st.booleans()):
        tmo = stream_times()
        k = draw(st.integers(1, 6))
        speed = block(draw, tmo.size, k, finite)
        effort = block(draw, tmo.size, k, finite) if draw(st.booleans()) else None
        if effort is not None and draw(st.booleans()):
            speed = np.full_like(speed, np.nan)  # PX4: commands only
        unit = draw(st.sampled_from(["N", "us", "norm"]))
        names = tuple(f"m{i}" for i in range(k)) if draw(st.booleans()) else ()
        kw["motors"] = MotorStream(tmo, speed, effort, effort_unit=unit, names=names)
    if not shared_time_base and draw(st.booleans()):
        tt = stream_times()
        m = tt.size
        kw["truth"] = TruthStream(
            tt,
            block(draw, m, 3, finite),
            block(draw, m, 3, finite),
            block(draw, m, 4, finite),
            block(draw, m, 3, finite),
            block(draw, m, 3, finite) if draw(st.booleans()) else None,
        )
    metadata = draw(st.dictionaries(text, st.dictionaries(text, text, max_size=3), max_size=2))
    return FlightLog(**kw, imu=imu, metadata=metadata)


def assert_same_log(a: FlightLog, b: FlightLog) -> None:
    """Same streams, identical timestamps and bit-identical values (NaN where NaN); same metadata."""
    assert set(a.streams()) == set(b.streams())
    for name, sa in a.streams().items():
        sb = b.streams()[name]
        np.testing.assert_array_equal(sa.t_ns, sb.t_ns, err_msg=name)
        va, vb = dict(sa.values()), dict(sb.values())
        assert set(va) == set(vb), name
        for field, x in va.items():
            np.testing.assert_array_equal(x, vb[field], err_msg=f"{name}.{field}")
        for attr in ("source", "effort_unit", "names"):
            if hasattr(sa, attr):
                assert getattr(sa, attr) == getattr(sb, attr), f"{name}.{attr}"
    assert dict(a.metadata) == dict(b.metadata)
