"""Where the test suite's compile time goes: JAX's trace, lowering and XLA seconds per test, per
worker (figures, not a test).

A pytest plugin on JAX's compile-duration events (`jax.monitoring`): each worker writes
`stages_<worker>.json` (test id -> seconds by stage) into SUITE_STAGES_OUT; run as a script on
that folder it prints each worker's totals and the tests with the most of them:

    SUITE_STAGES_OUT=outputs/suite_stages PYTHONPATH=experiments/benchmarks \\
        python -m pytest -q -n 2 --dist loadfile tests -p suite_stages
    python experiments/benchmarks/suite_stages.py outputs/suite_stages [N]

Stages: `trace` (jaxpr_trace_duration: Python tracing, nested jitted functions' traces included),
`lower` (jaxpr_to_mlir_module_duration), `xla` (backend_compile_duration: XLA's compile, or
loading the executable on a persistent-cache hit), and `wall` (the test's setup, call and teardown,
pytest's own durations); each worker's files are listed with their sums, then the programs by
function name over all workers (`programs_<worker>.json`: a trace is booked under the traced
function's name, lowering and XLA under `jit(name)`), and the count and seconds of the small ones. Seconds outside any test (collection,
module fixtures' first use between tests) are booked under "between".
"""

from __future__ import annotations

import collections
import json
import os
import sys

STAGES = {"jaxpr_trace_duration": "trace", "jaxpr_to_mlir_module_duration": "lower", "backend_compile_duration": "xla"}
COLUMNS = (*STAGES.values(), "wall")  # a report's columns: the stages, then the test's wall time

_current = {"test": "between"}
_seconds: dict = collections.defaultdict(lambda: collections.defaultdict(float))
_programs: dict = collections.defaultdict(lambda: collections.defaultdict(float))  # by function name


def _listener(event: str, duration: float, fun_name: str = "?", **kw) -> None:
    stage = STAGES.get(event.rsplit("/", 1)[-1])
    if stage:
        _seconds[_current["test"]][stage] += duration
        _programs[fun_name][stage] += duration
        _programs[fun_name]["n_" + stage] += 1


def pytest_configure(config):
    import jax.monitoring

    jax.monitoring.register_event_duration_secs_listener(_listener)


def pytest_runtest_protocol(item, nextitem):
    _current["test"] = item.nodeid  # setup, call and teardown of this test


def pytest_runtest_logreport(report):
    _seconds[report.nodeid]["wall"] += report.duration  # setup, call and teardown


def pytest_runtest_logfinish(nodeid, location):
    _current["test"] = "between"


def pytest_unconfigure(config):
    out = os.environ.get("SUITE_STAGES_OUT")
    if not out:
        return
    os.makedirs(out, exist_ok=True)
    worker = os.environ.get("PYTEST_XDIST_WORKER", "main")
    with open(os.path.join(out, f"stages_{worker}.json"), "w") as f:
        json.dump({t: dict(s) for t, s in _seconds.items()}, f, indent=1)
    with open(os.path.join(out, f"programs_{worker}.json"), "w") as f:
        json.dump({p: dict(s) for p, s in _programs.items()}, f, indent=1)


def report(folder: str, n: int = 25) -> None:
    rows = []
    names = sorted(f for f in os.listdir(folder) if f.startswith("stages_") and f.endswith(".json"))
    if len(names) > 1:  # under xdist the controller's file holds its copies of the workers' durations
        names = [f for f in names if f != "stages_main.json"]
    for name in names:
        worker = name[len("stages_"):-len(".json")]
        with open(os.path.join(folder, name)) as f:
            per_test = json.load(f)
        if not per_test:
            continue
        total = {s: sum(t.get(s, 0.0) for t in per_test.values()) for s in COLUMNS}
        print(f"{worker}: " + ", ".join(f"{s} {v:.1f} s" for s, v in total.items()) + f" ({len(per_test)} tests)")
        rows += [(t.get("wall", 0.0), worker, test, t) for test, t in per_test.items()]
        files = collections.defaultdict(lambda: collections.defaultdict(float))
        for test, t in per_test.items():
            for s, v in t.items():
                files[test.split("::")[0]][s] += v
        for file, t in sorted(files.items(), key=lambda kv: -kv[1].get("wall", 0.0)):
            print(f"  {file}: " + ", ".join(f"{s} {t.get(s, 0.0):.1f}" for s in COLUMNS))
    print("\n| test | worker | trace s | lower s | xla s | wall s |\n|---|---|---|---|---|---|")
    for _, worker, test, t in sorted(rows, reverse=True)[:n]:
        print(f"| {test} | {worker} | " + " | ".join(f"{t.get(s, 0.0):.2f}" for s in COLUMNS) + " |")
    programs = collections.defaultdict(lambda: collections.defaultdict(float))
    for name in os.listdir(folder):
        if name.startswith("programs_") and name.endswith(".json"):
            with open(os.path.join(folder, name)) as f:
                for program, t in json.load(f).items():
                    for s, v in t.items():
                        programs[program][s] += v
    seconds = lambda t: sum(t.get(s, 0.0) for s in STAGES.values())
    small = [t for t in programs.values() if t.get("n_xla") and seconds(t) / t["n_xla"] < 0.1]
    print(f"\nprograms by name, all workers ({len(programs)} names); those under 0.1 s a compile: "
          f"{int(sum(t['n_xla'] for t in small))} compiles, {sum(seconds(t) for t in small):.1f} s")
    print("| program | traces | trace s | compiles | lower s | xla s |\n|---|---|---|---|---|---|")
    for program, t in sorted(programs.items(), key=lambda kv: -seconds(kv[1]))[:n]:
        print(f"| {program} | {int(t.get('n_trace', 0))} | {t.get('trace', 0.0):.1f} | {int(t.get('n_xla', 0))} | "
              f"{t.get('lower', 0.0):.1f} | {t.get('xla', 0.0):.1f} |")


if __name__ == "__main__":
    report(sys.argv[1], int(sys.argv[2]) if len(sys.argv) > 2 else 25)
