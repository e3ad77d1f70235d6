"""The ``metrics.json`` tree, defined once: every group of keys with what each key means.

``docs/metrics.md`` is generated from :data:`METRICS_DOC` (:func:`render_markdown`;
``python -m qtrhlog.records.metrics_tree docs/metrics.md`` writes it), and the tests check that
the file is what this definition renders and that every key an analysis writes is defined here
(:func:`undocumented_keys`). A key that changes meaning or disappears bumps
:data:`~qtrhlog.records.analysis.METRICS_SCHEMA`.
"""

from __future__ import annotations

import sys
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from qtrhlog.records.serialise import JsonValue


@dataclass(frozen=True)
class Prose:
    """A paragraph of the document (markdown, line breaks kept)."""

    text: str


@dataclass(frozen=True)
class Row:
    """Keys (relative to their group; ``<name>`` stands for any name) and what they mean."""

    keys: tuple[str, ...]
    meaning: str


@dataclass(frozen=True)
class Table:
    """A group's keys as a two-column table."""

    rows: tuple[Row, ...]


Block = Prose | Table


@dataclass(frozen=True)
class Group:
    """One part of the tree: ``key`` is its dotted prefix (``""`` for the top level; ``<name>`` for
    any name), ``heading`` its section title."""

    key: str
    heading: str
    blocks: tuple[Block, ...]

    def keys(self) -> tuple[str, ...]:
        """The keys its tables define."""
        return tuple(k for b in self.blocks if isinstance(b, Table) for r in b.rows for k in r.keys)


@dataclass(frozen=True)
class MetricsDoc:
    """The whole tree: the title, the format rules, then the groups in order."""

    title: str
    preamble: tuple[Block, ...]
    groups: tuple[Group, ...]

    def group(self, key: str) -> Group:
        return next(g for g in self.groups if g.key == key)


def _block_markdown(b: Block) -> str:
    if isinstance(b, Prose):
        return b.text
    rows = [f"| {', '.join(f'`{k}`' for k in r.keys)} | {r.meaning} |" for r in b.rows]
    return "\n".join(["| key | meaning |", "|---|---|", *rows])


def render_markdown(doc: MetricsDoc) -> str:
    """``docs/metrics.md``: the title, the preamble, then each group's heading and blocks."""
    parts = [f"# {doc.title}", *(_block_markdown(b) for b in doc.preamble)]
    for g in doc.groups:
        parts.append(f"## {g.heading}")
        parts.extend(_block_markdown(b) for b in g.blocks)
    return "\n\n".join(parts) + "\n"


def undocumented_keys(metrics: Mapping[str, JsonValue], doc: MetricsDoc | None = None) -> list[str]:
    """The keys of a ``metrics.json`` object that a table of ``doc`` should define and does not:
    the top level, and the first level of each group with a table (``<name>`` groups for every
    name: ``estimators.cf``, ...)."""
    doc = doc or METRICS_DOC
    out = []
    for g in doc.groups:
        defined = {k.split(".")[0] for k in g.keys()}
        if not defined:
            continue
        for prefix, node in _nodes(metrics, g.key):
            if isinstance(node, Mapping):
                out.extend(f"{prefix}{k}" for k in node if k not in defined)
    return sorted(out)


def _nodes(metrics: Mapping[str, JsonValue], key: str) -> list[tuple[str, object]]:
    """``(dotted prefix, node)`` of every node ``key`` names (``<...>`` parts match every key)."""
    found: list[tuple[str, object]] = [("", metrics)]
    for part in key.split(".") if key else ():
        nxt = []
        for prefix, node in found:
            if not isinstance(node, Mapping):
                continue
            names = list(node) if part.startswith("<") else [part] if part in node else []
            nxt.extend((f"{prefix}{n}.", node[n]) for n in names)
        found = nxt
    return found


METRICS_DOC = MetricsDoc(
    title="`metrics.json` — the numbers of a qtrhlog report",
    preamble=(
        Prose(
            "Every report folder written by `qtrhlog analyse` (and, per log, by "
            "`qtrhlog report`) holds\n"
            "`metrics.json`: every number the report shows, under stable keys. "
            "`index.html` and `summary.md`\n"
            "are rendered from this same object; every number in the HTML carries "
            '`data-metric="<dotted key>"`\n'
            "naming its key here, and a test checks that the shown text equals the "
            "value formatted to 4\n"
            "significant digits."
        ),
        Prose("Format rules"),
        Prose(
            "- Canonical JSON: keys sorted, 2-space indent, UTF-8, trailing newline. "
            "Floats are rounded to 9\n"
            "  significant digits; NaN and infinities are `null`. The same inputs "
            "and options give a\n"
            "  byte-identical file (no timestamps; no paths other than the input "
            "path *as given*).\n"
            "- Units are in the key names (`_s`, `_hz`, `_deg`, `_rad`, `_rad_s`, "
            "`_m_s2`, `_m`). Angles in\n"
            "  `score_*`, `calibration.summary` and `best_estimator` are degrees; "
            "everything the stages return\n"
            "  themselves is SI (radians).\n"
            '- Per-axis quantities are `{"x", "y", "z"}` (body frame FLU) or '
            '`{"roll", "pitch", "yaw"}` (ZYX Euler\n'
            "  angles of `R_WB`).\n"
            "- `schema` is `qtrhlog.metrics/1`; it changes when a key changes "
            "meaning or disappears. New keys may\n"
            "  appear without a schema change.\n"
            "- A dotted key addresses a leaf: "
            "`estimators.cf.score_vs_reference.tilt_rms_deg`; list items by\n"
            "  index (`sections.3.state`). `--check` thresholds and `--golden` "
            "tolerances use these keys with\n"
            "  fnmatch wildcards."
        ),
    ),
    groups=(
        Group(
            key="",
            heading="Top level",
            blocks=(
                Table(
                    (
                        Row(("schema",), "`qtrhlog.metrics/1`"),
                        Row(("log",), "what was analysed (below)"),
                        Row(("calibration",), "the IMU calibration applied before estimating (below)"),
                        Row(
                            ("pseudo_reference",),
                            (
                                "on a log with neither a reference nor truth (unless "
                                "`--no-pseudo-reference`): `used`, `estimator` (`ekf7-rts`), `label`, "
                                "`tilt_sigma_deg` "
                                "(`median`, `p95` of the smoother's 1-sigma tilt uncertainty), `notes`, "
                                "`heading` (false without a magnetometer: its yaw is then the gyro's "
                                "integral and heading and yaw are not scored against it); "
                                "or `used` false and `reason`. The scores are then against it "
                                "(reference kind `pseudo-reference`)"
                            ),
                        ),
                        Row(("estimators",), "one entry per estimator run (below)"),
                        Row(
                            ("best_estimator",),
                            (
                                "`name`, `against` (`reference` or `truth`), `tilt_rms_deg`: the "
                                "estimator with the smallest tilt (inclination) RMS error against the "
                                "reference (truth when there is no reference) among the ranked scores "
                                "(`score_vs_*.ranked`: never a diverged estimator, never a score over "
                                "fewer than 50 samples) and never an unbounded-drift estimator (`gyro`); "
                                "all `null` when nothing could be ranked. `tied_with`: the other ranked "
                                "estimators whose tilt RMS does not differ significantly from the best "
                                "one's (a tie; a paired delete-one-block jackknife of the RMS difference "
                                "over 20 equal-time blocks of the reference (from every k-th sample, at "
                                "most 50 000 per score), Student's t at 95 %; untestable differences, "
                                "fewer than 5 shared blocks, count as ties); `tie_test`: that test in "
                                "words (`null` when it was not run); `drifting`: `{name: {tilt_rms_deg, "
                                "tilt_drift_deg_per_min}}` of the unbounded-drift estimators whose tilt "
                                "RMS was smaller but were not crowned; `accel_tilt_information`: `false` "
                                "when `flight.horizontal_specific_force_rms_m_s2` is below "
                                "`flight.accel_tilt_info_level_m_s2` (the accelerometer says nothing "
                                "about tilt in this flight, eq. 4.28), `true` above, `null` without a "
                                "flight"
                            ),
                        ),
                        Row(("vibration",), "the vibration analysis (below)"),
                        Row(("absorber",), "the suggested three-axis absorber mount (below)"),
                        Row(
                            ("alpha_sweep",),
                            "the complementary filter scored for many alphas (figs. 7.4–7.5; below)",
                        ),
                        Row(
                            ("flight",),
                            (
                                "`motors_on_s`: seconds from the first IMU sample to the first motor "
                                "sample above idle (`null`: no motors, or never on); `fig79_lpf_alpha`: "
                                "the low-pass alpha of fig. 7.9 (0.98, section 7.2); "
                                "`horizontal_specific_force_rms_m_s2`: RMS of the low-passed (fig. 7.9 "
                                "filter) body x-y specific force from motors-on to the end (`null` "
                                "without motors-on), the tilt the accelerometer can show in flight (eq. "
                                "4.28); `accel_tilt_info_level_m_s2`: the level below which the report "
                                "says the accelerometer carries no tilt information (0.3 m/s², g·sin "
                                "1.75°)"
                            ),
                        ),
                        Row(
                            ("position",),
                            (
                                "position-regulator statistics from truth, for simulated `position` "
                                "scenarios only (below); `{}` otherwise"
                            ),
                        ),
                        Row(("sections",), "the report's sections in order (below)"),
                        Row(
                            ("warnings",),
                            ("readers' and stages' warnings (repairs, skipped estimators, failed stages)"),
                        ),
                        Row(("provenance",), "where the numbers come from (below)"),
                    )
                ),
            ),
        ),
        Group(
            key="log",
            heading="`log`",
            blocks=(
                Table(
                    (
                        Row(("name",), "the input's file stem"),
                        Row(("path",), "the input path as given on the command line"),
                        Row(("format",), "`mcap`, `ulog`, `csv`"),
                        Row(("sha256",), "of the input file's bytes"),
                        Row(("duration_s",), "last minus first IMU timestamp"),
                        Row(("imu_rate_hz",), "1 / median IMU interval"),
                        Row(
                            ("streams.<name>",),
                            (
                                "per present stream (`imu`, `mag`, `reference`, `motors`, `thermopile`, "
                                "`truth`), the statistics of `qtrhlog info`: `count`, `rate_hz`, "
                                "`mean_rate_hz`, `jitter`, `t_start_s`, `t_end_s`, `gaps`, "
                                "`largest_gap_s`, `nonfinite`, `held_fraction`, `unlogged_columns` (see "
                                "`qtrhlog info --help`)"
                            ),
                        ),
                        Row(
                            ("scenario",),
                            "the simulator's scenario from the log's metadata (`\"\"` for real logs)",
                        ),
                        Row(
                            ("vehicle",),
                            (
                                'the simulated frame (`classic` / `qtrh`) from the metadata (`""` for '
                                "real logs)"
                            ),
                        ),
                    )
                ),
            ),
        ),
        Group(
            key="calibration",
            heading="`calibration`",
            blocks=(
                Prose(
                    "The same object as the `calibration` of `qtrhlog estimate --json`: `mode` "
                    "(`auto`, `none`, `file`),\n"
                    "`applied` (bool), `file` (the path given, when applied) and `note` (what was "
                    "or was not applied, and why).\n"
                    "When applied also `accel_applied` (bool: the misalignment too, not only the "
                    "gyro bias), `source`\n"
                    "(`estimated from the log` or `file`) and the calibration\n"
                    "record's own keys "
                    "(`qtrhlog.records.calibration.Calibration.to_dict()`): "
                    "`accel.R_correction` (eq.\n"
                    "7.1), `accel.misalignment_roll_rad`, `accel.misalignment_pitch_rad`, "
                    "`accel.misalignment_stderr_rad`,\n"
                    "`accel.tilt_reference` (`level`, or `reference` when the log has a "
                    "reference attitude: the vehicle\n"
                    "may stand tilted, and only the difference is misalignment), "
                    "`accel.mean_m_s2`, `accel.noise_m_s2`,\n"
                    "`accel.norm_m_s2`, `gyro.bias_rad_s`, `gyro.bias_stderr_rad_s`, "
                    "`gyro.noise_rad_s`, `gyro.bias_resolved`,\n"
                    "`static_window.*` (`t_start_s`, `t_end_s`, `n_samples`, how it was "
                    "found), `verdicts`, `assumptions`.\n"
                    "`summary` repeats the headline numbers in display units: "
                    "`misalignment_roll_deg`,\n"
                    "`misalignment_pitch_deg`, `gyro_bias_deg_s` (x, y, z)."
                ),
            ),
        ),
        Group(
            key="estimators.<name>",
            heading="`estimators.<name>`",
            blocks=(
                Prose(
                    "Default set: `cf`, `ekf7`, `ekf9`, `kf1d`, `gyro` (plus `cf-thermopile` "
                    "when the log has a\n"
                    "thermopile); `--estimators` chooses others (the accelerometer-only "
                    "`accel`, `cf-literal`, the\n"
                    "comparators `imufusion`, `madgwick`, `mahony`)."
                ),
                Table(
                    (
                        Row(
                            ("ran",),
                            (
                                "false when the estimator could not run (`failure` says why, and a "
                                "warning is listed)"
                            ),
                        ),
                        Row(("params",), "the parameters used"),
                        Row(
                            ("notes",), 'the estimator\'s remarks (e.g. "no magnetometer: yaw is gyro-only")'
                        ),
                        Row(
                            ("diverged_at_s",),
                            (
                                "when divergence was detected, else `null` (the EKFs and smoothers: a "
                                "fatal state, an innovation window far outside its band, a bias beyond "
                                "any physical one, or a rest at which the tilt is more than 5 deg from "
                                "the accelerometer's; the notes say which)"
                            ),
                        ),
                        Row(
                            ("diverged",),
                            (
                                "true when divergence was detected (a warning says so; its scores are "
                                "not ranked)"
                            ),
                        ),
                        Row(
                            ("final_gyro_bias_rad_s",),
                            "last bias estimate (x, y, z) for filters that estimate it, else `null`",
                        ),
                        Row(
                            ("score_vs_reference", "score_vs_truth"),
                            (
                                "headline errors in degrees: `roll_rms_deg`, `pitch_rms_deg`, "
                                "`yaw_rms_deg`, `roll_max_abs_deg`, `pitch_max_abs_deg`, "
                                "`yaw_max_abs_deg`, `inclination_rms_deg` and `inclination_max_deg` (the "
                                "tilt error: the angle between the estimated and the reference gravity "
                                "direction, 2·arccos(√(w² + z²)) of q_e = q_est ⊗ q_ref⁻¹ in the world "
                                "frame, as BROAD defines it, Laidig et al., Data 6(7):72, 2021), "
                                "`heading_rms_deg` and `heading_max_deg` (2·arctan(\\|z / w\\|) of q_e: "
                                "the rotation about the vertical; `null` without a reference yaw), "
                                '`tilt_rms_deg` = `inclination_rms_deg` (the one definition of "tilt '
                                'RMS" in qtrhlog, and the best-estimator ranking; it is *not* '
                                "√(roll_rms² + pitch_rms²), which overstates the tilt near ±90° pitch), "
                                "`scored_window` (the name of the log's own scored phase the headline "
                                "numbers are over, e.g. BROAD's `movement`; `null` = the whole overlap), "
                                "`whole_log_tilt_rms_deg` (beside a scored window: the tilt RMS over the "
                                "whole overlap; `null` without one), `rest_offset_roll_deg`, "
                                "`rest_offset_pitch_deg` (the mean error over the static phase: a "
                                "constant offset at rest, e.g. a vehicle standing on a slope calibrated "
                                "as level; `null` without a static phase), `flight_tilt_rms_deg` (the "
                                "inclination RMS over the flight phase only, the dynamic error beside "
                                "the offset), `reference_kind` (what was scored against: `simulation "
                                "truth`, `motion capture`, `potentiometers`, `onboard estimate` (a "
                                "filter on the vehicle, not truth), `pseudo-reference` or `unknown`, "
                                "from the reference's source), `latency_s` (> 0: the estimate lags), "
                                "`latency_stderr_s` (its standard error: a delete-one-segment jackknife "
                                "over up to 8 segments; `null` when fewer than 3 segments of 4 x the "
                                "largest lag fit), `latency_significant` (different from 0 at 95 % by "
                                "Student's t, and the peak correlation above "
                                "`latency.null_correlation`); `null` for an axis the reference does not "
                                "measure; `n_samples` (the samples the inclination was scored over), "
                                "`ranked` (false for a diverged estimator or fewer than 50 samples: such "
                                "a score is marked in the report, warned about and never "
                                "`best_estimator`), `unranked_reason` (why not, else `null`), "
                                "`tilt_drift_deg_per_min` (hypot of the least-squares slopes of the roll "
                                "and pitch errors against time, over the whole overlap, from the same "
                                "thinned samples: the drift an estimator without absolute tilt shows)"
                            ),
                        ),
                        Row(
                            ("vs_reference", "vs_truth"),
                            (
                                "the evaluate stage's full record (`AttitudeEvaluation.to_dict()`, "
                                "radians): `reference.kind` (as `reference_kind` above), "
                                "`metrics.<axis>.{rms_rad, max_abs_rad, mean_rad, p95_rad, n}` for the "
                                "axes `roll`, `pitch`, `yaw` and the angles `inclination`, `heading` "
                                "(angles ≥ 0: `mean_rad` is the mean angle), `scored_window` (`{name, "
                                "how, n_samples}` or `null`: with a scored window every headline number "
                                "is over it), `phases.<static/flight/vibration/no_vibration/whole_log>` "
                                "(`whole_log`: the whole-overlap figures beside a scored window), "
                                "`latency` (`latency_s`, `stderr_s`, `segments`, `significant`, "
                                "`peak_correlation`, `null_correlation`: the peak two unrelated signals "
                                "with these spectra exceed at some searched lag with at most 0.1 % "
                                "probability (normal, Bonferroni), `compensated`, `method`, `max_lag_s`, "
                                "`grid_dt_s`, `axes`, `note`), `bias_error`, `nees`, `absent_axes`, "
                                "`notes`"
                            ),
                        ),
                    )
                ),
                Prose(
                    "`vs_truth` / `score_vs_truth` exist only for simulated logs (with "
                    "truth); `vs_reference` only when the\n"
                    "log has a reference attitude. With both, per-phase errors (`phases`) "
                    "are in `vs_reference` and the\n"
                    "truth-only statistics (`bias_error`, `nees`) in `vs_truth` (each "
                    "computed once)."
                ),
            ),
        ),
        Group(
            key="vibration",
            heading="`vibration`",
            blocks=(
                Prose(
                    "The vibration stage's record (`VibrationReport.to_dict()`): "
                    "`rms_accel_m_s2.{x,y,z}` and\n"
                    "`rms_gyro_rad_s` (RMS above the PSD's lower frequency), "
                    "`vibe.{max,p95,median}_m_s2`,\n"
                    "`vibe.level_m_s2` (the worst axis's p95, ArduPilot's VIBE scale), "
                    "`vibe.verdict` (`normal` < 15,\n"
                    "`acceptable` < 30, `high` < 60, `problem` m/s²), `clipping.*`, "
                    "`dominant.peak_hz.{x,y,z}` and its\n"
                    "spread, `rotor_hz.{p5,p50,p95}`, `harmonic_rms_m_s2`, `psd.*` (window, "
                    "segment, resolution),\n"
                    "`sampling.*`, `notes`."
                ),
            ),
        ),
        Group(
            key="absorber",
            heading="`absorber`",
            blocks=(
                Prose(
                    "The suggested mount (`AbsorberDesign.to_dict()`): per axis "
                    "`axes.<x|y|z>.target_hz`, the predicted\n"
                    "RMS amplitude ratios (mounted / as logged) `ratio_at_target`, "
                    "`ratio_spectral`, `ratio_tracked`\n"
                    "(and `_pad_only` variants), `mass_ratio`, `damping`, `method`, "
                    "`chassis_kg`, `notes`."
                ),
            ),
        ),
        Group(
            key="alpha_sweep",
            heading="`alpha_sweep`",
            blocks=(
                Prose(
                    "Present when the log has a reference attitude (`{}` otherwise): "
                    "`alphas`, `roll_rms_rad`,\n"
                    "`pitch_rms_rad`, `combined_rms_rad` per alpha (the tilt RMS: the "
                    "inclination error's, as\n"
                    "everywhere; only when the reference lacks roll or pitch throughout is "
                    "it the RMS of the axis it has,\n"
                    "and `criterion` says so), `best_alpha` (minimises `combined_rms_rad`), "
                    "`best_crossover_hz`, `phases.<vibration|no_vibration>` with the\n"
                    "same per phase, `reference`, `criterion`, `notes`."
                ),
            ),
        ),
        Group(
            key="position",
            heading="`position` (simulated position scenarios)",
            blocks=(
                Table(
                    (
                        Row(
                            ("horizontal_rms_m",),
                            "RMS of the horizontal distance from the set-point over the run",
                        ),
                        Row(("horizontal_max_m",), "its maximum"),
                        Row(
                            ("steady_state_x_m", "steady_state_y_m"),
                            (
                                "mean error over the last 10 % of the run (the steady-state error of "
                                "section 7.3)"
                            ),
                        ),
                        Row(("final_horizontal_m",), "distance at the last sample"),
                        Row(("setpoint_W_m",), "the set-point (metadata `setpoint_{x,y,z}_m`, else 0)"),
                    )
                ),
            ),
        ),
        Group(
            key="sections",
            heading="`sections`",
            blocks=(
                Prose(
                    "One entry per report section, in order: `key`, `title`, `state` (`done` "
                    "/ `skipped`), `reason`\n"
                    "(why it was skipped; empty when done), `thesis_figures` (e.g. "
                    '`["7.8"]`), `figures` (unused, `[]`).\n'
                    "Keys: `takeoff_raw` (figs. 4.1, 7.6), `takeoff_corrected` (7.7), "
                    "`attitude` (7.8), `accel_filtered`\n"
                    "(7.9), `accel_pitch` (7.10), `estimator_error`, `bias`, `alpha_sweep` "
                    "(7.4, 7.5), `vibration`,\n"
                    "`absorber`, `position` (7.11, 7.13–7.15)."
                ),
            ),
        ),
        Group(
            key="provenance",
            heading="`provenance`",
            blocks=(
                Table(
                    (
                        Row(
                            ("input.path", "input.sha256", "input.format"),
                            "the input as given, its hash, its format",
                        ),
                        Row(
                            ("qtrhlog_version", "python_version"),
                            "the versions of qtrhlog and of Python that wrote the file",
                        ),
                        Row(
                            ("library_versions",),
                            "numpy, scipy, pandas, numba, filterpy, mcap, matplotlib, pyulog",
                        ),
                        Row(
                            ("command_line",),
                            (
                                "the command as run (`qtrhlog analyse …`; for `qtrhlog report` the "
                                "report command)"
                            ),
                        ),
                        Row(
                            ("configuration",),
                            (
                                "`estimators`, `alpha`, `calibration`, `calibration_file`, `figures`, "
                                "`estimator_params` (the parameters given by `--params`/`--set`, per "
                                "estimator)"
                            ),
                        ),
                        Row(
                            ("seeds",),
                            (
                                "every metadata entry whose key contains `seed` (`<record>.<key>`), e.g. "
                                "the simulator's"
                            ),
                        ),
                        Row(
                            ("log_metadata",),
                            (
                                "the log's metadata records (simulation configuration, vehicle "
                                "parameters; `time_range` when `--start`/`--end` cut the log: the bounds "
                                "as given, `start_ns`/`end_ns` on the log's clock, the span before the "
                                "cut)"
                            ),
                        ),
                    )
                ),
                Prose("`--golden` comparisons ignore `provenance.*` and `warnings` by default."),
            ),
        ),
    ),
)


def main(argv: list[str]) -> int:
    """Write ``docs/metrics.md`` (the path given) from :data:`METRICS_DOC`."""
    if len(argv) != 1:
        sys.stderr.write("usage: python -m qtrhlog.records.metrics_tree docs/metrics.md\n")
        return 2
    Path(argv[0]).write_text(render_markdown(METRICS_DOC), encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
