"""``stream_stats``'s held fraction, computed column by column (no (n, columns) copy of a stream)."""

from __future__ import annotations

import numpy as np

from qtrhlog.io.summary import stream_stats
from qtrhlog.records import MotorStream


def test_held_fraction_counts_rows_equal_to_the_previous_in_every_column(rng):
    # A sensor sampled-and-held 4x: of the n - 1 intervals, those inside a hold repeat every value.
    n, hold = 4000, 4
    t_ns = np.arange(n, dtype=np.int64) * 1_000_000
    fresh = rng.normal(size=(n // hold, 4))
    speed = np.repeat(fresh, hold, axis=0)
    effort = np.full((n, 4), np.nan)  # entirely NaN: "not logged", equal to itself for holding
    st = stream_stats(MotorStream(t_ns=t_ns, rotor_speed_rad_s=speed, effort=effort, effort_unit="1"))
    want = (n - n // hold) / (n - 1)  # every interval but the n/hold - 1 hold boundaries
    assert st["held_fraction"] == want
    assert st["unlogged_columns"] == [f"rotor{i + 1}_cmd_1" for i in range(4)]
    # One column changing alone breaks the hold of its rows only.
    speed2 = speed.copy()
    speed2[1::hold, 2] += 1.0  # the second row of each hold differs from the first
    st2 = stream_stats(MotorStream(t_ns=t_ns, rotor_speed_rad_s=speed2, effort=effort, effort_unit="1"))
    assert st2["held_fraction"] == (n - n // hold - 2 * (n // hold)) / (n - 1)
