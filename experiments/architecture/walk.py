"""Where a config travels: the calls that receive `make_train`'s config, or a part of it, while
`make_train(TrainConfig())` builds the trainer and traces one training run (`jax.eval_shape`, so
nothing compiles or runs).

    python experiments/architecture/walk.py

Prints each call that receives the config or one of its sub-configs (module, function, which
part), then: stays (runs of consecutive such calls in one room, the config's own methods left
out: they are reads of data), the rooms entered, climbs (a
call from a lower floor's code into a higher floor's, as a callback does), returns to a room
already left, and how often a `validate` ran. Rooms and floors are `tests/test_architecture.py`'s;
a module of the layout before the rooms is placed by `OLD_ROOMS`.
"""

from __future__ import annotations

import dataclasses
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.join(ROOT, "tests"))
sys.path.insert(0, os.getcwd())  # the checkout being walked (run from its root)

from test_architecture import FLOORS  # noqa: E402

# modules of the layout before the rooms, by the room their code lives in now
OLD_ROOMS = {"arm": "physics", "env": "task", "primitives": "task", "runner": "running", "checkpoint": "running",
             "rundir": "running", "logger": "running", "experiment": "running", "catalogue": "running",
             "results": "analysis", "report": "analysis", "viz": "analysis", "export": "analysis", "mlp_baseline": "baselines"}


def room(module: str) -> str:
    part = module.split(".")[1] if "." in module else module
    return OLD_ROOMS.get(part, part)


def parts(cfg) -> dict:
    """id -> dotted name of the config and every dataclass inside it."""
    out = {}

    def visit(x, name):
        if dataclasses.is_dataclass(x) and id(x) not in out:
            out[id(x)] = name
            for f in dataclasses.fields(x):
                visit(getattr(x, f.name), f"{name}.{f.name}")

    visit(cfg, "cfg")
    return out


def main() -> None:
    import jax

    from airhockey_jax.config import RunConfig, TrainConfig
    from airhockey_jax.train import conditions_pytree, make_train

    cond = jax.tree.map(lambda x: x[0], conditions_pytree(RunConfig()))
    cfg = TrainConfig(n_episodes=2)
    known = parts(cfg)
    calls = []

    def profile(frame, event, arg):
        if event != "call":
            return
        module = frame.f_globals.get("__name__", "")
        if not module.startswith("airhockey_jax"):
            return
        code = frame.f_code
        args = [frame.f_locals.get(n) for n in code.co_varnames[: code.co_argcount + code.co_kwonlyargcount]]
        seen = [known[id(a)] for a in args if id(a) in known]
        if seen:
            up = frame.f_back
            while up is not None and not up.f_globals.get("__name__", "").startswith("airhockey_jax"):
                up = up.f_back
            calls.append((module, code.co_name, seen[0], up.f_globals["__name__"] if up is not None else "",
                          up.f_code.co_name if up is not None else ""))

    sys.setprofile(profile)
    try:
        fns = make_train(cfg)
        jax.eval_shape(fns.train, jax.random.key(0), cond)
    finally:
        sys.setprofile(None)

    for m, f, p, by, _ in calls:
        print(f"  {m}.{f}  <- {p}  (called from {by or 'outside'})")
    rooms = [room(m) for m, *_ in calls if room(m) != "config"]  # the config's own methods are reads of data
    stays = [r for i, r in enumerate(rooms) if i == 0 or r != rooms[i - 1]]
    climbs = sum(bool(by) and FLOORS.get(room(m), 0) > FLOORS.get(room(by), 0) for m, _, _, by, _ in calls)
    returns = sum(r in stays[:i] for i, r in enumerate(stays))
    validates = sum(f == "validate" and by_f != "validate" for _, f, _, _, by_f in calls)  # not a part's inside a whole's
    print(f"{len(calls)} calls with the config or a part; {len(stays)} stays in {len(set(rooms))} rooms "
          f"({' -> '.join(stays)}); {climbs} climbs to a higher floor, {returns} returns to a room already left; "
          f"the config validated {validates} times (a whole's validate counts its parts' once)")


if __name__ == "__main__":
    main()
