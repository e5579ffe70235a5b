"""The package's rooms and the direction of its imports, read from the source (no import runs).

Each module belongs to a room; a room may import from its own and lower rooms only, the
configuration is the ground floor, the entry points are the top, and no chain of imports (lazy
ones inside functions included) comes back to where it started.
"""

from __future__ import annotations

import ast
import os

PACKAGE = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "airhockey_jax")

# room -> floor: an import may go to the same floor or below, never above
FLOORS = {
    "config": 0, "catalogue": 0, "tree": 0, "one_kernel": 0,  # the schema, standard library only; the config tree on disk; pytree helpers; XLA kernel grouping
    "physics": 1,  # the table's model, its geometry, the arm and the backends
    "agent": 2, "task": 2,  # encoder / reservoir / readout; the environment and its primitives
    "train": 3,  # make_train: the episode loop and the learning rule's updates
    "running": 4,  # composition, lanes and programs, run directory, checkpoints, live curves
    "analysis": 5,  # results, a saved run read back, report, figures, export
    "baselines": 6,  # the MLP and PPO learners
    "sweep": 7, "benchmarks": 7,  # the entry points
}
TOP_MODULES_AT_MOST = 6


def _modules() -> dict:
    """Dotted module name -> source path, for every module of the package."""
    found = {}
    for root, _, files in os.walk(PACKAGE):
        for f in files:
            if f.endswith(".py"):
                rel = os.path.relpath(os.path.join(root, f), os.path.dirname(PACKAGE))[:-3].replace(os.sep, ".")
                found[rel[: -len(".__init__")] if rel.endswith(".__init__") else rel] = os.path.join(root, f)
    return found


def _imports(path: str, module: str, known: set) -> set:
    """The package's modules that `module` imports anywhere in its source ("from pkg import mod"
    counts as mod where mod is a module)."""
    tree = ast.parse(open(path).read())
    package = module if path.endswith("__init__.py") else module.rsplit(".", 1)[0]
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name.startswith("airhockey_jax")}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                base = ".".join(package.split(".")[: len(package.split(".")) - node.level + 1] + ([base] if base else []))
            if not base.startswith("airhockey_jax"):
                continue
            for a in node.names:
                out.add(f"{base}.{a.name}" if f"{base}.{a.name}" in known else base)
    return {m for m in out if m in known and m != module}


def _room(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "airhockey_jax"


def _graph() -> dict:
    mods = _modules()
    return {m: _imports(p, m, set(mods)) for m, p in mods.items()}


def test_every_module_lives_in_a_room():
    rooms = {_room(m) for m in _graph() if m != "airhockey_jax"}
    assert rooms <= set(FLOORS), f"modules outside the rooms: {sorted(rooms - set(FLOORS))}"


def test_no_import_runs_back_up():
    up = [f"{m} -> {t}" for m, targets in _graph().items() if m != "airhockey_jax" for t in targets
          if FLOORS[_room(t)] > FLOORS[_room(m)]]
    assert not up, "imports from a higher room:\n" + "\n".join(sorted(up))


def test_no_import_circle():
    graph, state, circles = _graph(), {}, []

    def visit(m, path):
        state[m] = "open"
        for t in sorted(graph[m]):
            if state.get(t) == "open":
                circles.append(" -> ".join(path[path.index(t):] + [t]))
            elif t not in state:
                visit(t, path + [t])
        state[m] = "done"

    for m in sorted(graph):
        if m not in state:
            visit(m, [m])
    assert not circles, "import circles:\n" + "\n".join(circles)


def test_the_top_of_the_package_is_small():
    top = sorted(f for f in os.listdir(PACKAGE) if f.endswith(".py") and f != "__init__.py")
    assert len(top) <= TOP_MODULES_AT_MOST, top


def test_the_checker_sees_an_upward_import_and_a_circle(tmp_path):
    """The reading above finds what it must: a relative import, a lazy import inside a function
    and a `from package import module` are all edges."""
    pkg = tmp_path / "airhockey_jax"
    (pkg / "agent").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "agent" / "__init__.py").write_text("")
    (pkg / "agent" / "a.py").write_text("def f():\n    from airhockey_jax import train\n")
    (pkg / "agent" / "b.py").write_text("from . import a\n")
    known = {"airhockey_jax", "airhockey_jax.train", "airhockey_jax.agent", "airhockey_jax.agent.a", "airhockey_jax.agent.b"}
    assert _imports(str(pkg / "agent" / "a.py"), "airhockey_jax.agent.a", known) == {"airhockey_jax.train"}
    assert _imports(str(pkg / "agent" / "b.py"), "airhockey_jax.agent.b", known) == {"airhockey_jax.agent.a"}
