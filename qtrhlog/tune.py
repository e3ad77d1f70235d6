"""Tune an estimator's parameters against the logs' references, with leave-one-log-out
cross-validation (``qtrhlog tune``).

A composition like :mod:`qtrhlog.pipeline`: read -> calibrate -> estimate -> evaluate, run many
times. Each log is read and calibrated once (:func:`prepare_log`); the estimator then runs on its
prepared inputs through the compiled kernels for each parameter vector the optimiser asks for.

Criterion. ``tilt`` (default): the RMS of the inclination error (the angle between estimated and
reference gravity direction, :mod:`qtrhlog.evaluate.attitude_error`) over the log's scored window
(BROAD's ``movement``; the whole overlap when the log names none); ``heading``: the RMS of the
heading error (needs a magnetometer in every log). Over several logs the objective is the *mean of
the per-log RMS* [deg], so every log weighs the same whatever its length (BROAD reports per-trial
figures the same way). Inside the optimiser each reference sample is paired with the estimate's
nearest sample (its timestamps never change, so the pairing is computed once); a sample whose
estimate is not finite counts as a 180 deg error, so a parameter vector that makes the filter
diverge is never rewarded for leaving samples out. The numbers reported (default, in-sample,
cross-validated) are the evaluate stage's own (:func:`qtrhlog.evaluate.evaluate_prepared`,
interpolated onto the reference times), the figures ``qtrhlog estimate --params FILE`` prints.

Search. Each tunable parameter (declared with its bounds by the estimator's registry entry,
:attr:`~qtrhlog.estimate.EstimatorSpec.tunable`) is searched in log10 (they are scales: densities,
time constants). One parameter: bounded Brent (``scipy.optimize.minimize_scalar``,
``method="bounded"``); several: Nelder-Mead with bounds (``scipy.optimize.minimize``) from the
current values, initial simplex steps of :data:`SIMPLEX_STEP_DEC` decades (the cross-validation
folds from the optimum on every log, steps of :data:`FOLD_STEP_DEC`). Both stop at
:data:`XTOL_DEC` decades (2.3 % in the value), well below what the logs resolve. An optimum within
:data:`EDGE_DEC` decades of a bound is reported (the best value may lie beyond the range).

Parallel runs. The logs of one parameter vector are independent runs: with ``workers`` > 1 they
run concurrently in a pool of that many processes, started once per :func:`tune` (from a
forkserver on POSIX, as :mod:`qtrhlog.batch`'s pool) and given the prepared logs once, and the
cross-validation folds are optimised concurrently (a thread each, sharing the pool, which then
always has runs queued). Processes, not threads: the kernels release the GIL, but the numpy work
and the allocations around them held two threads to 1.0-1.2x on two BROAD trials for cf and
ekf7 where two processes reached 1.4-1.9x. Each search stays in this process and receives its
per-log errors in its logs' order, and a run asked for twice is made once, so the means, the
search paths, every result and the run count are the same, bit for bit, for any number of
workers. Default: the CPUs this process may use, at most one per log (:func:`default_workers`).
The CPU time reported is this process's and the workers' (each reports its own with its results).

Cross-validation. With N >= 2 logs, for each log i the parameters are tuned on the other N - 1 and
log i is scored with them: its *cross-validated* error, beside its *in-sample* error (parameters
tuned on all N). A cross-validated error close to the in-sample one says the tuning generalises;
far above it, that it fits the particular logs.
"""

from __future__ import annotations

import math
import os
import pickle
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import Executor, Future
from dataclasses import dataclass, field
from typing import Any, Literal, NamedTuple

import numpy as np
from numpy.typing import NDArray

from qtrhlog.errors import MissingStreamError, UsageError
from qtrhlog.records import FlightLog

Criterion = Literal["tilt", "heading"]
CRITERIA: tuple[str, ...] = ("tilt", "heading")

#: optimiser's tolerance on each parameter [decades]: 0.01 = 2.3 % in the value
XTOL_DEC = 0.01
#: Nelder-Mead's initial simplex step per parameter [decades] (a factor 3.2)
SIMPLEX_STEP_DEC = 0.5
#: the same for each cross-validation fold, started from the optimum on every log: one log less
#: moves the optimum little, and a small simplex finds it in fewer runs [decades] (a factor 1.4)
FOLD_STEP_DEC = 0.15
#: an optimum this close to a bound [decades] is reported as on the edge of the search range
EDGE_DEC = 0.05
#: function evaluations per tuned parameter allowed to Nelder-Mead (each a run over every log)
MAX_EVALS_PER_PARAM = 60
#: error counted for a sample whose estimate is not finite [deg]
NONFINITE_ERROR_DEG = 180.0
#: modules the worker pool's forkserver imports before it forks the workers
FORKSERVER_PRELOAD = ("__main__", "qtrhlog.tune", "qtrhlog.estimate", "qtrhlog.evaluate")

Progress = Callable[[str, int, int], None]


@dataclass(frozen=True, eq=False)
class TuneLog:
    """One log prepared for tuning: calibrated, its estimator inputs, the reference prepared for
    the evaluate stage, and the fast pairing of scored reference samples with estimate samples."""

    name: str
    log: FlightLog
    inputs: Any  #: :class:`qtrhlog.estimate.EstimatorInputs`
    reference: Any  #: :class:`qtrhlog.evaluate.ScoringReference`
    est_index: NDArray[np.int64]  #: nearest estimate sample of each scored reference sample
    ref_euler_rad: NDArray[np.float64]  #: the reference at those samples
    ref_up: NDArray[np.float64]  #: the reference's up direction in the body there
    calibration_note: str = ""

    @property
    def has_mag(self) -> bool:
        return self.log.mag is not None


@dataclass(frozen=True)
class LogResult:
    """Errors on one log [deg]: defaults, tuned on every log, tuned on the others (None with one log)."""

    name: str
    n_scored: int
    default_deg: float
    in_sample_deg: float
    cv_deg: float | None
    cv_params: Mapping[str, float] = field(default_factory=dict)
    #: when the run with the parameters tuned on every log / on the other logs diverged [s]
    in_sample_diverged_at_s: float | None = None
    cv_diverged_at_s: float | None = None


@dataclass(frozen=True)
class TuneResult:
    """The outcome of :func:`tune`; :meth:`tables` is what the parameter file holds."""

    estimator: str
    criterion: str
    tuned: tuple[str, ...]
    params: Mapping[str, float]  #: tuned on every log
    base: Mapping[str, Any]  #: parameters held fixed (as given)
    logs: tuple[LogResult, ...]
    warnings: tuple[str, ...]
    method: str
    n_runs: int
    wall_s: float
    cpu_s: float  #: this process's CPU time and its workers'
    workers: int = 1  #: processes the runs were spread over (1: this process)

    def tables(self) -> dict[str, dict[str, Any]]:
        """``{estimator: base + tuned}``, as ``--params FILE`` reads it."""
        from qtrhlog.estimate.params_spec import merged

        return merged({self.estimator: dict(self.base)}, {self.estimator: dict(self.params)})

    def mean(self, key: str) -> float | None:
        vals = [getattr(r, key) for r in self.logs]
        return None if any(v is None for v in vals) else float(np.mean(vals))

    def to_dict(self) -> dict[str, Any]:
        return {
            "estimator": self.estimator,
            "criterion": self.criterion,
            "tuned": list(self.tuned),
            "params": dict(self.params),
            "base": dict(self.base),
            "method": self.method,
            "logs": [
                {
                    "name": r.name,
                    "n_scored": r.n_scored,
                    "default_deg": r.default_deg,
                    "in_sample_deg": r.in_sample_deg,
                    "cv_deg": r.cv_deg,
                    "cv_params": dict(r.cv_params),
                    "in_sample_diverged_at_s": r.in_sample_diverged_at_s,
                    "cv_diverged_at_s": r.cv_diverged_at_s,
                }
                for r in self.logs
            ],
            "mean_default_deg": self.mean("default_deg"),
            "mean_in_sample_deg": self.mean("in_sample_deg"),
            "mean_cv_deg": self.mean("cv_deg"),
            "warnings": list(self.warnings),
            "n_runs": self.n_runs,
            "workers": self.workers,
            "wall_s": self.wall_s,
            "cpu_s": self.cpu_s,
        }


def prepare_log(log: FlightLog, name: str, *, calibration: str = "auto", against: str = "auto") -> TuneLog:
    """Calibrate ``log`` (the ``--calibration`` policy) and prepare its scoring once.

    A log without a reference (or simulation truth) is a :class:`MissingStreamError`: there is
    nothing to tune against.
    """
    from qtrhlog.calibrate import resolve_calibration
    from qtrhlog.estimate import inputs_from_log
    from qtrhlog.evaluate import prepare_reference
    from qtrhlog.evaluate.attitude_error import up_in_body

    cal = resolve_calibration(log, calibration)
    c = cal.log
    window = None if cal.calibration is None else cal.calibration.static_window
    ref = prepare_reference(c, against, static_window=window, phases=False)  # type: ignore[arg-type]
    if ref is None:
        raise MissingStreamError(
            f"{name}: no reference attitude or simulation truth to tune against", stream="reference"
        )
    inputs = inputs_from_log(c)
    t_est = inputs.t_ns
    t_ref = ref.stream.t_ns
    sel = np.ones(len(t_ref), dtype=bool) if ref.scored is None else ref.scored[0].copy()
    sel &= (t_ref >= t_est[0]) & (t_ref <= t_est[-1])
    sel &= np.all(np.isfinite(ref.stream.euler_rad[:, :2]), axis=1)
    if not sel.any():
        raise MissingStreamError(f"{name}: the reference does not overlap the IMU", stream="reference")
    tr = t_ref[sel]
    k = np.clip(np.searchsorted(t_est, tr), 1, len(t_est) - 1)
    nearest = np.where(tr - t_est[k - 1] <= t_est[k] - tr, k - 1, k).astype(np.int64)
    ref_e = np.ascontiguousarray(ref.stream.euler_rad[sel])
    return TuneLog(
        name=name,
        log=c,
        inputs=inputs,
        reference=ref,
        est_index=nearest,
        ref_euler_rad=ref_e,
        ref_up=up_in_body(ref_e),
        calibration_note=cal.note or "",
    )


def fast_error_deg(tl: TuneLog, euler_rad: NDArray[np.float64], criterion: str) -> float:
    """The optimiser's RMS error [deg] of an estimate on one log (module docstring)."""
    from qtrhlog.evaluate.attitude_error import heading_error_rad, up_in_body

    e = euler_rad[tl.est_index]
    if criterion == "tilt":
        a = up_in_body(e)
        err = np.arctan2(np.linalg.norm(np.cross(a, tl.ref_up), axis=1), np.einsum("ij,ij->i", a, tl.ref_up))
        keep = np.ones(len(err), dtype=bool)
    else:
        err = heading_error_rad(e, tl.ref_euler_rad)
        keep = np.isfinite(tl.ref_euler_rad[:, 2])
    d = np.degrees(err[keep])
    d = np.where(np.isfinite(d), d, NONFINITE_ERROR_DEG)
    return float(np.sqrt(np.mean(d * d))) if d.size else NONFINITE_ERROR_DEG


def evaluated_error_deg(tl: TuneLog, estimate: Any, criterion: str) -> float:
    """The evaluate stage's RMS [deg] of ``criterion`` on one log (inside its scored window)."""
    from qtrhlog.evaluate import evaluate_prepared

    ev, _ = evaluate_prepared(estimate, tl.log, tl.reference, phases=False)
    m = ev.angles["inclination" if criterion == "tilt" else "heading"]
    return NONFINITE_ERROR_DEG if m is None else math.degrees(m.rms)


class Scored(NamedTuple):
    """One scored run: its error [deg] and when it diverged [s] (None: it did not)."""

    error_deg: float
    diverged_at_s: float | None


class _Done(NamedTuple):
    """What a worker sends back: the run's result and the CPU time it spent since its last report."""

    value: Any  #: the error [deg] (float) or :class:`Scored`
    cpu_s: float


@dataclass(frozen=True, eq=False)
class _Runs:
    """What one run needs: the prepared logs, the estimator, the tuned and the fixed parameters and
    the criterion (each worker process holds a copy)."""

    name: str
    logs: Sequence[TuneLog]
    tunables: Sequence[Any]
    base: Mapping[str, Any]
    criterion: str

    def values(self, x: NDArray[np.float64]) -> dict[str, float]:
        return {
            t.name: float(10.0**v if t.log else v)
            for t, v in zip(self.tunables, np.atleast_1d(x), strict=True)
        }

    def params(self, x: NDArray[np.float64] | None) -> Any:
        """The estimator's parameters at ``x`` (None: the fixed ones, the search's start)."""
        from qtrhlog.estimate.params_spec import estimator_params, merged

        given = {self.name: dict(self.base)}
        return estimator_params(self.name, given if x is None else merged(given, {self.name: self.values(x)}))

    def run(self, j: int, x: NDArray[np.float64] | None) -> Any:
        from qtrhlog.estimate import run_estimator

        return run_estimator(self.name, self.logs[j].inputs, self.params(x), covariance=False)

    def fast_error(self, j: int, x: NDArray[np.float64]) -> float:
        """The optimiser's error on log ``j`` at ``x`` (:func:`fast_error_deg`)."""
        return fast_error_deg(self.logs[j], self.run(j, x).attitude.euler_rad, self.criterion)

    def scored_error(self, j: int, x: NDArray[np.float64] | None) -> Scored:
        """The evaluate stage's error on log ``j`` at ``x`` (:func:`evaluated_error_deg`), and when
        that run diverged."""
        est = self.run(j, x)
        return Scored(evaluated_error_deg(self.logs[j], est, self.criterion), est.diverged_at_s)


#: the worker process's copy of the runs (set by :func:`_worker_init`)
_WORKER_RUNS: _Runs | None = None


class _KeepReadOnly(pickle.Pickler):
    """Pickles read-only arrays as read-only (numpy's own pickling makes them writeable): numba
    types a read-only array apart from a writeable one, so a worker runs the very kernels this
    process would, and loads them from the same cache."""

    def reducer_override(self, obj: Any) -> Any:
        if type(obj) is np.ndarray and not obj.flags.writeable:
            return _read_only, (np.array(obj),)
        return NotImplemented


def _read_only(a: NDArray[Any]) -> NDArray[Any]:
    a.setflags(write=False)
    return a


def _pickled(runs: _Runs) -> bytes:
    import io

    buf = io.BytesIO()
    _KeepReadOnly(buf, protocol=pickle.HIGHEST_PROTOCOL).dump(runs)
    return buf.getvalue()


#: the worker's CPU time already reported to the parent [s] (:func:`_worker_cpu_s`)
_WORKER_CPU_REPORTED = 0.0


def _worker_init(payload: bytes, parent_pid: int) -> None:
    """A pool worker's start: exit with this process's parent (:mod:`qtrhlog.process_guard`),
    then the runs from the parent's bytes."""
    from qtrhlog.process_guard import die_with_parent

    global _WORKER_RUNS
    die_with_parent(parent_pid)
    _WORKER_RUNS = pickle.loads(payload)  # noqa: S301 - our own bytes, from the parent process


def _worker_cpu_s() -> float:
    """The worker's CPU time since its previous report (the first: since the process started, its
    imports and the logs' unpickling included) [s]."""
    global _WORKER_CPU_REPORTED
    now = time.process_time()
    d, _WORKER_CPU_REPORTED = now - _WORKER_CPU_REPORTED, now
    return d


def _worker_fast_error(j: int, x: NDArray[np.float64]) -> _Done:
    assert _WORKER_RUNS is not None
    return _Done(_WORKER_RUNS.fast_error(j, x), _worker_cpu_s())


def _worker_scored_error(j: int, x: NDArray[np.float64] | None) -> _Done:
    assert _WORKER_RUNS is not None
    return _Done(_WORKER_RUNS.scored_error(j, x), _worker_cpu_s())


def _worker_ready(_k: int) -> _Done:
    return _Done(0.0, _worker_cpu_s())


def _start_pool(runs: _Runs, n_workers: int) -> tuple[Executor, float]:
    """``n_workers`` processes, each given ``runs`` once, and their start-up CPU time [s].

    From a forkserver on POSIX (importing :data:`FORKSERVER_PRELOAD` once), as the batch pool: no
    locks or library thread pools inherited from this process, which may run threads (the CLI's
    progress bar); spawned elsewhere. One library thread each. The runs are pickled with the
    arrays' read-only flags (:class:`_KeepReadOnly`).
    """
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    from qtrhlog.process_guard import one_library_thread

    ctx = multiprocessing.get_context("forkserver" if os.name == "posix" else "spawn")
    if os.name == "posix":
        # the forkserver (started once per process, by the first pool) imports the estimators and
        # the evaluate stage, so each worker forked from it starts in ~0.1 s, not ~1.5 s; the
        # default preload (the caller's __main__) stays
        ctx.set_forkserver_preload(list(FORKSERVER_PRELOAD))
    with one_library_thread():
        pool = ProcessPoolExecutor(
            n_workers, mp_context=ctx, initializer=_worker_init, initargs=(_pickled(runs), os.getpid())
        )
        # start the workers inside the environment (the pool starts them on first use)
        started = sum(d.cpu_s for d in pool.map(_worker_ready, range(n_workers)))
    return pool, started


def default_workers(n_logs: int) -> int:
    """The default number of worker processes: the CPUs this process may run on, at most
    ``n_logs`` (a run is one log), at least 1."""
    try:
        cpus = len(os.sched_getaffinity(0))
    except AttributeError:  # no affinity call on this platform
        cpus = os.cpu_count() or 1
    return max(1, min(cpus, n_logs))


class _Objective:
    """Per-log errors of parameter vectors, memoised (folds share their first evaluations).

    Without a pool the runs are made here, one after another. With one, every run is submitted
    once, its future kept by key: the cross-validation folds, optimised concurrently (one thread
    each, :func:`_search_and_score`), wait on the same future when they ask for the same run, so
    the runs made (and :attr:`n_runs`) are the same set whatever the timing; each call gets its
    logs' errors back in its subset's order.
    """

    def __init__(self, runs: _Runs, pool: Executor | None = None, worker_cpu_s: float = 0.0):
        self.runs, self.pool = runs, pool
        self.memo: dict[tuple[int, tuple[float, ...]], float] = {}
        self.futures: dict[tuple[int, tuple[float, ...]], Future[_Done]] = {}
        self.n_runs = 0
        self.worker_cpu_s = worker_cpu_s  #: CPU time the pool's workers reported [s]
        self.stopped = False  #: set when the tune fails or is interrupted: the folds stop too
        self._lock = threading.Lock()
        self._cpu_lock = threading.Lock()

    @staticmethod
    def key(x: NDArray[np.float64]) -> tuple[float, ...]:
        return tuple(np.round(np.atleast_1d(x), 12).tolist())

    def _count_cpu(self, f: Future[_Done]) -> None:
        if not f.cancelled() and f.exception() is None:
            with self._cpu_lock:
                self.worker_cpu_s += f.result().cpu_s

    def _submit(self, remote: Callable[..., _Done], *args: Any) -> Future[_Done]:
        assert self.pool is not None
        if self.stopped:
            raise _Stopped
        self.n_runs += 1
        f = self.pool.submit(remote, *args)
        f.add_done_callback(self._count_cpu)
        return f

    def log_errors(self, subset: Sequence[int], x: NDArray[np.float64]) -> list[float]:
        k = self.key(x)
        x = np.array(x, dtype=np.float64)  # the optimiser may reuse its array
        if self.pool is None:
            for j in dict.fromkeys(subset):
                if (j, k) not in self.memo:
                    self.n_runs += 1
                    self.memo[(j, k)] = self.runs.fast_error(j, x)
            return [self.memo[(j, k)] for j in subset]
        with self._lock:
            futures = []
            for j in subset:
                f = self.futures.get((j, k))
                if f is None:
                    f = self.futures[(j, k)] = self._submit(_worker_fast_error, j, x)
                futures.append(f)
        return [float(f.result().value) for f in futures]

    def log_error(self, j: int, x: NDArray[np.float64]) -> float:
        return self.log_errors([j], x)[0]

    def mean_error(self, subset: Sequence[int], x: NDArray[np.float64]) -> float:
        """The mean over ``subset`` of the per-log errors, summed in ``subset``'s order."""
        return float(np.mean(self.log_errors(subset, x)))

    def scored_errors(self, tasks: list[tuple[int, NDArray[np.float64] | None]]) -> list[Scored]:
        """The evaluate stage's error of each ``(log, x)`` task, in the tasks' order."""
        if self.pool is None:
            self.n_runs += len(tasks)
            return [self.runs.scored_error(j, x) for j, x in tasks]
        with self._lock:
            futures = [self._submit(_worker_scored_error, j, x) for j, x in tasks]
        return [f.result().value for f in futures]


class _Stopped(Exception):
    """Raised in a fold's thread once the tune has failed or been interrupted elsewhere."""


def _search_space(
    tunables: Sequence[Any], start: Any
) -> tuple[NDArray[np.float64], list[tuple[float, float]]]:
    bounds = [(math.log10(t.lower), math.log10(t.upper)) if t.log else (t.lower, t.upper) for t in tunables]
    x0 = []
    for t, (lo, hi) in zip(tunables, bounds, strict=True):
        v = getattr(start, t.name, None)
        if v is None or (t.log and not v > 0):
            x0.append(0.5 * (lo + hi))
        else:
            x0.append(min(max(math.log10(v) if t.log else float(v), lo), hi))
    return np.array(x0), bounds


def _optimise(
    obj: _Objective,
    subset: Sequence[int],
    x0: NDArray[np.float64],
    bounds: list[tuple[float, float]],
    step: float = SIMPLEX_STEP_DEC,
) -> NDArray[np.float64]:
    from scipy.optimize import minimize, minimize_scalar

    if len(bounds) == 1:
        r = minimize_scalar(
            lambda v: obj.mean_error(subset, np.array([v])),
            bounds=bounds[0],
            method="bounded",
            options={"xatol": XTOL_DEC},
        )
        return np.array([float(r.x)])
    n = len(bounds)
    simplex = [x0.copy()]
    for i in range(n):
        x = x0.copy()
        lo, hi = bounds[i]
        x[i] = x[i] + step if x[i] + step <= hi else x[i] - step
        simplex.append(x)
    r = minimize(
        lambda x: obj.mean_error(subset, x),
        x0,
        method="Nelder-Mead",
        bounds=bounds,
        options={
            "xatol": XTOL_DEC,
            "fatol": 1e-4,
            "initial_simplex": np.array(simplex),
            "maxfev": MAX_EVALS_PER_PARAM * n,
        },
    )
    return np.asarray(r.x, dtype=np.float64)


def _edge_warnings(
    obj: _Objective, x: NDArray[np.float64], bounds: list[tuple[float, float]], what: str
) -> list[str]:
    out = []
    values = obj.runs.values(x)
    for t, v, (lo, hi) in zip(obj.runs.tunables, x, bounds, strict=True):
        side = "lower" if v - lo < EDGE_DEC else "upper" if hi - v < EDGE_DEC else None
        if side is not None:
            out.append(
                f"tune {obj.runs.name} ({what}): optimum {t.name} = {values[t.name]:.4g} is on the {side} "
                f"edge of the search range [{t.lower:g}, {t.upper:g}]; the best value may lie beyond it"
            )
    return out


def tune(
    logs: Sequence[TuneLog],
    estimator: str,
    *,
    params_to_tune: Sequence[str] | None = None,
    criterion: Criterion = "tilt",
    base: Mapping[str, Any] | None = None,
    cross_validate: bool = True,
    progress: Progress | None = None,
    workers: int | None = None,
) -> TuneResult:
    """Tune ``estimator`` on ``logs`` (prepared by :func:`prepare_log`); see the module docstring.

    ``params_to_tune``: names among the estimator's tunables (default: its ``tune_default``);
    ``base``: the other parameters, held fixed (a tuned name in ``base`` is the search's start).
    ``workers``: processes to run the logs in (default :func:`default_workers`; at most one per
    log; 1: all in this process); the result is the same for any number.
    """
    from qtrhlog.estimate.params_spec import estimator_params, tunables

    if criterion not in CRITERIA:
        raise UsageError(f"--criterion must be one of {', '.join(CRITERIA)}, not {criterion!r}")
    if not logs:
        raise UsageError("tune needs at least one log with a reference")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise UsageError(f"--workers must be a whole number >= 1, not {workers!r}")
    if criterion == "heading":
        no_mag = [tl.name for tl in logs if not tl.has_mag]
        if no_mag:
            raise UsageError(
                "--criterion heading needs a magnetometer in every log (absolute heading); "
                f"none in: {', '.join(no_mag)}"
            )
    tun = tunables(estimator, params_to_tune)
    base = dict(base or {})
    start = estimator_params(estimator, {estimator: base})
    runs = _Runs(estimator, tuple(logs), tun, base, criterion)
    x0, bounds = _search_space(tun, start)
    n = len(logs)
    n_workers = default_workers(n) if workers is None else min(workers, n)
    t_wall, t_cpu = time.perf_counter(), time.process_time()
    pool, started_cpu_s = _start_pool(runs, n_workers) if n_workers > 1 else (None, 0.0)
    try:
        obj = _Objective(runs, pool, started_cpu_s)
        x_all, cv_x, warnings, scores = _search_and_score(obj, x0, bounds, cross_validate, progress)
    finally:
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)
    results = []
    for j, tl in enumerate(logs):
        default, inside, cv = scores[j]
        at_in, at_cv = inside.diverged_at_s, None if cv is None else cv.diverged_at_s
        for at, which in ((at_in, "on every log"), (at_cv, "on the other logs")):
            if at is not None:
                warnings.append(
                    f"{estimator} with the parameters tuned {which} diverged on {tl.name} at t = {at:.3g} s "
                    "(its notes say why): its error there is a diverged estimate's"
                )
        results.append(
            LogResult(
                name=tl.name,
                n_scored=int(tl.est_index.size),
                default_deg=default.error_deg,
                in_sample_deg=inside.error_deg,
                cv_deg=None if cv is None else cv.error_deg,
                cv_params=runs.values(cv_x[j]) if j in cv_x else {},
                in_sample_diverged_at_s=at_in,
                cv_diverged_at_s=at_cv,
            )
        )
    method = (
        f"{'bounded Brent (minimize_scalar)' if len(tun) == 1 else 'Nelder-Mead with bounds (minimize)'} "
        f"in log10, xtol {XTOL_DEC:g} decades; criterion: mean over logs of the {criterion} RMS"
    )
    if n < 2 and cross_validate:
        warnings.append("one log: no cross-validation (leave-one-log-out needs at least two logs)")
    return TuneResult(
        estimator=estimator,
        criterion=criterion,
        tuned=tuple(t.name for t in tun),
        params=runs.values(x_all),
        base={k: v for k, v in base.items() if k not in {t.name for t in tun}},
        logs=tuple(results),
        warnings=tuple(warnings),
        method=method,
        n_runs=obj.n_runs,
        wall_s=time.perf_counter() - t_wall,
        cpu_s=time.process_time() - t_cpu + obj.worker_cpu_s,
        workers=n_workers,
    )


def _concurrent_folds(
    obj: _Objective,
    folds: int,
    x_all: NDArray[np.float64],
    bounds: list[tuple[float, float]],
    tick: Progress,
    total: int,
) -> dict[int, NDArray[np.float64]]:
    """The folds' optima, each fold optimised in its own thread, their runs sharing the pool: the
    pool always has work queued (a fold alone has N - 1 runs per step for the workers). Each
    fold's search is the one it makes alone (its own errors, in its own order)."""
    from concurrent.futures import ThreadPoolExecutor, as_completed

    n = len(obj.runs.logs)
    tick(f"cross-validate: {folds} folds", 1, total)
    out: dict[int, NDArray[np.float64]] = {}
    with ThreadPoolExecutor(folds, thread_name_prefix="qtrhlog-fold") as threads:
        futures = {
            threads.submit(_optimise, obj, [j for j in range(n) if j != i], x_all, bounds, FOLD_STEP_DEC): i
            for i in range(folds)
        }
        try:
            for done, f in enumerate(as_completed(futures), 1):
                i = futures[f]
                out[i] = f.result()
                tick(f"cross-validate: {done} of {folds} folds done", min(1 + done, total - 1), total)
        except BaseException:
            obj.stopped = True  # the other folds stop at their next step
            raise
    return out


def _search_and_score(
    obj: _Objective,
    x0: NDArray[np.float64],
    bounds: list[tuple[float, float]],
    cross_validate: bool,
    progress: Progress | None,
) -> tuple[
    NDArray[np.float64],
    dict[int, NDArray[np.float64]],
    list[str],
    list[tuple[Scored, Scored, Scored | None]],
]:
    """The optimum on every log, the folds' optima, the edge warnings and each log's ``(default,
    in-sample, cross-validated)`` error (:func:`tune`)."""
    logs = obj.runs.logs
    n = len(logs)
    folds = n if (cross_validate and n >= 2) else 0
    total = 1 + folds
    tick = progress or (lambda _s, _d, _t: None)
    tick(f"tune {obj.runs.name} on {n} log(s)", 0, total)
    everything = list(range(n))
    x_all = _optimise(obj, everything, x0, bounds)
    warnings = _edge_warnings(obj, x_all, bounds, f"all {n} logs")
    cv_x: dict[int, NDArray[np.float64]] = {}
    if obj.pool is None or folds < 2:
        for i in range(folds):
            tick(f"cross-validate: leave out {logs[i].name}", 1 + i, total)
            cv_x[i] = _optimise(obj, [j for j in everything if j != i], x_all, bounds, FOLD_STEP_DEC)
    else:
        cv_x = _concurrent_folds(obj, folds, x_all, bounds, tick, total)
    tick("score", total, total)
    tasks: list[tuple[int, NDArray[np.float64] | None]] = []
    for j in everything:
        tasks += [(j, None), (j, x_all)] + ([(j, cv_x[j])] if j in cv_x else [])
    vals = iter(obj.scored_errors(tasks))
    scores = [(next(vals), next(vals), next(vals) if j in cv_x else None) for j in everything]
    return x_all, cv_x, warnings, scores


def params_file_text(result: TuneResult, command_line: str = "") -> str:
    """The parameter file of ``result`` (``--params FILE`` reads it), with a header of what it is."""
    from qtrhlog.estimate.params_spec import dump_params_toml

    head = [f"qtrhlog tune: {result.estimator}, criterion {result.criterion}, on {len(result.logs)} log(s)"]
    if command_line:
        head.append(command_line)
    mi, mc = result.mean("in_sample_deg"), result.mean("cv_deg")
    head.append(
        f"mean RMS: in-sample {mi:.3f} deg"
        + ("" if mc is None else f", leave-one-log-out cross-validated {mc:.3f} deg")
    )
    return dump_params_toml(result.tables(), header=head)
