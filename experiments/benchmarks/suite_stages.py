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
loading the executable on a persistent-cache hit). Seconds outside any test (collection,
module fixtures' first use between tests) are booked under "between".
"""

from __future__ import annotations

import collections
import json
import os
import sys

STAGES = {"jaxpr_trace_duration": "trace", "jaxpr_to_mlir_module_duration": "lower", "backend_compile_duration": "xla"}

_current = {"test": "between"}
_seconds: dict = collections.defaultdict(lambda: collections.defaultdict(float))


def _listener(event: str, duration: float, **kw) -> None:
    stage = STAGES.get(event.rsplit("/", 1)[-1])
    if stage:
        _seconds[_current["test"]][stage] += duration


def pytest_configure(config):
    import jax.monitoring

    jax.monitoring.register_event_duration_secs_listener(_listener)


def pytest_runtest_protocol(item, nextitem):
    _current["test"] = item.nodeid  # setup, call and teardown of this test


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


def report(folder: str, n: int = 25) -> None:
    rows = []
    for name in sorted(os.listdir(folder)):
        if not (name.startswith("stages_") and name.endswith(".json")):
            continue
        worker = name[len("stages_"):-len(".json")]
        with open(os.path.join(folder, name)) as f:
            per_test = json.load(f)
        if not per_test:
            continue
        total = {s: sum(t.get(s, 0.0) for t in per_test.values()) for s in STAGES.values()}
        print(f"{worker}: " + ", ".join(f"{s} {v:.1f} s" for s, v in total.items()) + f" ({len(per_test)} tests)")
        rows += [(sum(t.values()), worker, test, t) for test, t in per_test.items()]
    print("\n| test | worker | trace s | lower s | xla s |\n|---|---|---|---|---|")
    for _, worker, test, t in sorted(rows, reverse=True)[:n]:
        print(f"| {test} | {worker} | " + " | ".join(f"{t.get(s, 0.0):.2f}" for s in STAGES.values()) + " |")


if __name__ == "__main__":
    report(sys.argv[1], int(sys.argv[2]) if len(sys.argv) > 2 else 25)
