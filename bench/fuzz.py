"""Fuzz the log readers: every input must give a FlightLog or a QtrhlogError (never another
exception, never a numpy warning, never a modified input). Not a test; prints the number of
executions and every failure found.

    python bench/fuzz.py --engine hypothesis --examples 20000            # all four formats
    python bench/fuzz.py --engine atheris --target mcap --runs 50000     # coverage-guided (atheris)

hypothesis: random bytes behind each format's magic, and byte-level mutations (flip, truncate,
insert, delete) of a small valid file of each format (``tests/io/fuzz_targets.py`` seeds, built
from the bundled datasets). atheris: libFuzzer's coverage-guided mutations of the same seed, with
qtrhlog's io modules instrumented.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
import traceback
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests" / "io"))

SUFFIX = {"mcap": ".mcap", "csv": ".csv", "dataflash": ".bin", "dataflash-text": ".log"}
MAGIC = {".mcap": b"\x89MCAP0\r\n", ".bin": b"\xa3\x95\x80", ".log": b"FMT, 128, 89, FMT, ", ".csv": b""}


def run_hypothesis(targets: list[str], examples: int) -> int:
    from fuzz_targets import mutate, read_bytes, seeds
    from hypothesis import HealthCheck, given, settings
    from hypothesis import strategies as st

    failures = 0
    for target in targets:
        suffix = SUFFIX[target]
        seed = seeds()[suffix]
        counts = {"runs": 0, "read": 0, "refused": 0}
        found: list[str] = []

        def one(data: bytes, counts=counts, suffix=suffix) -> None:
            counts["runs"] += 1
            with tempfile.TemporaryDirectory() as d:
                log = read_bytes(data, suffix, Path(d))
            counts["read" if log is not None else "refused"] += 1

        ops = st.lists(
            st.tuples(st.integers(0, 3), st.integers(0, 2**31), st.integers(0, 255)), min_size=1, max_size=6
        )
        inputs = st.one_of(
            ops.map(lambda o, seed=seed: mutate(seed, o)),
            st.binary(max_size=4096).map(lambda b, suffix=suffix: MAGIC[suffix] + b),
        )

        @settings(
            max_examples=examples,
            deadline=None,
            database=None,
            suppress_health_check=list(HealthCheck),
            report_multiple_bugs=True,
        )
        @given(inputs)
        def fuzz(data: bytes) -> None:
            one(data)

        t0 = time.perf_counter()
        try:
            fuzz()
        except BaseException as exc:  # noqa: BLE001 - report every kind of failure
            found.append("".join(traceback.format_exception(exc))[-3000:])
        dt = time.perf_counter() - t0
        print(
            f"{target:15s} hypothesis: {counts['runs']} executions in {dt:.1f} s "
            f"({counts['read']} read, {counts['refused']} refused with a QtrhlogError), "
            f"{len(found)} failure(s)"
        )
        for f in found:
            print(f)
        failures += len(found)
    return failures


def run_atheris(target: str, runs: int) -> None:
    import atheris

    with atheris.instrument_imports(include=["qtrhlog"]):
        # the readers are imported lazily by read_log: import them here so they get instrumented
        import qtrhlog.io.csv_reader
        import qtrhlog.io.dataflash_reader
        import qtrhlog.io.mcap_chunks
        import qtrhlog.io.mcap_reader
        import qtrhlog.io.plausibility
        import qtrhlog.io.ulog_reader  # noqa: F401
    from fuzz_targets import read_bytes, seeds

    suffix = SUFFIX[target]
    corpus = Path(tempfile.mkdtemp(prefix=f"qtrhlog-fuzz-{target}-"))
    (corpus / f"seed{suffix}").write_bytes(seeds()[suffix])
    work = Path(tempfile.mkdtemp(prefix="qtrhlog-fuzz-work-"))

    def one(data: bytes) -> None:
        read_bytes(data, suffix, work)

    artifacts = f"-artifact_prefix={work}/"  # crash inputs go to the temp folder, not the cwd
    print(f"atheris corpus {corpus}, crash artifacts in {work}", flush=True)
    atheris.Setup([sys.argv[0], f"-runs={runs}", "-max_len=200000", artifacts, str(corpus)], one)
    atheris.Fuzz()  # libFuzzer prints "Done N runs in S second(s)" and exits


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--engine", choices=("hypothesis", "atheris"), default="hypothesis")
    ap.add_argument("--target", choices=(*SUFFIX, "all"), default="all")
    ap.add_argument("--examples", type=int, default=5000, help="hypothesis examples per target")
    ap.add_argument("--runs", type=int, default=20000, help="atheris executions (one target)")
    a = ap.parse_args()
    if a.engine == "atheris":
        if a.target == "all":
            ap.error("atheris fuzzes one --target per process")
        run_atheris(a.target, a.runs)
        return
    targets = list(SUFFIX) if a.target == "all" else [a.target]
    sys.exit(1 if run_hypothesis(targets, a.examples) else 0)


if __name__ == "__main__":
    main()
