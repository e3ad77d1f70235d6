"""Property tests: random inputs to the FlightLog constructor and to every reader give a valid
FlightLog or a QtrhlogError, never another exception. Small ``max_examples`` here (CI); the long
runs are ``bench/fuzz.py``."""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
import pytest
from fuzz_targets import mutate, read_bytes, seeds
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from qtrhlog.errors import QtrhlogError
from qtrhlog.io import read_log
from qtrhlog.records import AttitudeStream, FlightLog, ImuStream, MagStream, MotorStream

CI = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
SUFFIXES = (".mcap", ".csv", ".bin", ".log")

any_floats = st.floats(allow_nan=True, allow_infinity=True, width=64)
time_dtypes = st.sampled_from([np.int64, np.float64, np.uint32, np.int16, np.float32])


@st.composite
def arrays(draw, n: int, width: int):  # noqa: ANN201
    """(n, width) values, sometimes with a wrong shape (the constructor must refuse it cleanly)."""
    rows = draw(st.sampled_from([n, n, n, max(n - 1, 0), n + 1]))
    cols = draw(st.sampled_from([width, width, width, width - 1, width + 1]))
    return draw(hnp.arrays(np.float64, (rows, max(cols, 0)), elements=any_floats))


@st.composite
def timestamps(draw, n: int):  # noqa: ANN201
    dtype = draw(time_dtypes)
    if np.issubdtype(dtype, np.floating):
        width = 32 if dtype == np.float32 else 64
        elements = st.one_of(st.floats(-1e9, 1e9, width=width), st.sampled_from([np.nan, np.inf, -np.inf]))
    else:
        info = np.iinfo(dtype)
        elements = st.integers(int(info.min), int(info.max))
    t = draw(hnp.arrays(dtype, n, elements=elements))
    if draw(st.booleans()):
        t = np.sort(t)
    return t


@st.composite
def flightlog_kwargs(draw):  # noqa: ANN201
    n = draw(st.integers(0, 12))
    kw = {"imu": ImuStream(draw(timestamps(n)), draw(arrays(n, 3)), draw(arrays(n, 3)))}
    if draw(st.booleans()):
        m = draw(st.integers(0, 6))
        kw["mag"] = MagStream(draw(timestamps(m)), draw(arrays(m, 3)))
    if draw(st.booleans()):
        m = draw(st.integers(0, 6))
        kw["reference"] = AttitudeStream(draw(timestamps(m)), draw(arrays(m, 3)), source="x")
    if draw(st.booleans()):
        m = draw(st.integers(0, 6))
        k = draw(st.integers(0, 5))
        kw["motors"] = MotorStream(draw(timestamps(m)), draw(arrays(m, k)), draw(arrays(m, k)))
    return kw


@CI
@given(st.data())
def test_flightlog_constructor_gives_a_log_or_a_qtrhlog_error(data) -> None:
    try:
        log = FlightLog(**data.draw(flightlog_kwargs()))
    except QtrhlogError:
        return
    t = log.imu.t_ns
    assert t.dtype == np.int64 and np.all(np.diff(t) > 0) and len(log.imu) >= 2
    assert not log.imu.gyro_rad_s.flags.writeable
    log.to_table()  # the tidy table works on anything the constructor accepted


@CI
@given(suffix=st.sampled_from(SUFFIXES), data=st.binary(max_size=2048), head=st.booleans())
def test_random_bytes_in_every_reader(suffix: str, data: bytes, head: bool) -> None:
    """Random bytes behind the format's own first bytes reach the reader proper."""
    prefix = {".mcap": b"\x89MCAP0\r\n", ".bin": b"\xa3\x95\x80", ".log": b"FMT, 128, 89, FMT, ", ".csv": b""}
    with tempfile.TemporaryDirectory() as d:
        read_bytes((prefix[suffix] if head else b"") + data, suffix, Path(d))


@CI
@given(
    suffix=st.sampled_from(SUFFIXES),
    ops=st.lists(
        st.tuples(st.integers(0, 3), st.integers(0, 2**31), st.integers(0, 255)), min_size=1, max_size=4
    ),
)
def test_mutated_valid_files(suffix: str, ops: list[tuple[int, int, int]]) -> None:
    with tempfile.TemporaryDirectory() as d:
        read_bytes(mutate(seeds()[suffix], ops), suffix, Path(d))


@CI
@given(
    rows=st.lists(
        st.lists(
            st.one_of(any_floats.map(repr), st.text(max_size=6), st.sampled_from(["", "nan", "1e999", "-0"])),
            min_size=5,
            max_size=9,
        ),
        max_size=8,
    )
)
def test_csv_reader_on_random_cells(rows: list[list[str]]) -> None:
    header = "t_s,gyro_x_rad_s,gyro_y_rad_s,gyro_z_rad_s,accel_x_m_s2,accel_y_m_s2,accel_z_m_s2"
    text = (
        header + "\n" + "\n".join(",".join(c.replace(",", ";").replace("\n", " ") for c in r) for r in rows)
    )
    with tempfile.TemporaryDirectory() as d:
        read_bytes(text.encode("utf-8", errors="surrogatepass"), ".csv", Path(d))


@pytest.mark.parametrize("suffix", SUFFIXES)
def test_seeds_are_valid(suffix: str, tmp_path: Path) -> None:
    """The mutation seeds themselves read (so the mutation tests start from valid files)."""
    assert read_bytes(seeds()[suffix], suffix, tmp_path) is not None


def test_csv_cut_inside_its_first_row_is_a_missing_imu(tmp_path: Path) -> None:
    """Found by bench/fuzz.py (was TypeError: FlightLog() missing 'imu')."""
    head = seeds()[".csv"].split(b"\n", 1)[0]
    p = tmp_path / "cut.csv"
    p.write_bytes(head + b"\n0")
    with pytest.raises(QtrhlogError, match="no IMU samples"):
        read_log(p)
