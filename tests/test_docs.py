"""The documents against the tests they cite: every test file a document names exists, and the
tolerances `docs/physics.md` states for the physics checks are the ones `tests/test_planar.py`
asserts."""

from __future__ import annotations

import glob
import os
import re

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DOCS = ["README.md", "tests/README.md", *sorted(glob.glob(os.path.join(ROOT, "docs", "*.md"))),
        *sorted(glob.glob(os.path.join(ROOT, "experiments", "**", "*.md"), recursive=True))]


def _read(path: str) -> str:
    with open(os.path.join(ROOT, path)) as f:
        return f.read()


def test_every_test_file_a_document_names_exists():
    missing = []
    for doc in DOCS:
        for name in set(re.findall(r"\b(test_[a-z0-9_]+)\.py\b", _read(doc))):
            if not os.path.isfile(os.path.join(ROOT, "tests", f"{name}.py")):
                missing.append(f"{os.path.relpath(os.path.join(ROOT, doc), ROOT)}: tests/{name}.py")
    assert not missing, "documents name test files that do not exist:\n" + "\n".join(sorted(missing))


def test_physics_doc_states_the_planar_tests_tolerances():
    """Each tolerance docs/physics.md gives for `planar` (float64 stages, float32 episodes,
    Warp's episodes, the substep kernel in ulp) is a tolerance test_planar.py asserts."""
    doc, test = _read("docs/physics.md"), _read("tests/test_planar.py")
    stated = re.findall(r"(?:to|within) (\d+e-\d+|\d+ ulp)", doc)
    assert len(stated) >= 4, stated
    for value in stated:
        if value.endswith("ulp"):
            assert f"maxulp={value.split()[0]}" in test, value
        else:
            assert re.search(rf"(?:atol|rtol)={re.escape(value)}\b", test), value


def test_every_module_path_a_document_names_exists():
    missing = []
    for doc in DOCS:
        for path in set(re.findall(r"\bairhockey_jax/[\w/]+\.py\b", _read(doc))):
            if not os.path.isfile(os.path.join(ROOT, path)):
                missing.append(f"{doc}: {path}")
    assert not missing, "documents name modules that do not exist:\n" + "\n".join(sorted(missing))


def test_every_command_a_document_gives_runs_a_module_that_exists():
    """The living documents (the dated records keep the commands as they were run)."""
    missing = []
    for doc in ["README.md", "tests/README.md", *sorted(glob.glob(os.path.join(ROOT, "docs", "*.md")))]:
        for module in set(re.findall(r"python -m (airhockey_jax[\w.]*)", _read(doc))):
            base = os.path.join(ROOT, *module.split("."))
            if not (os.path.isfile(base + ".py") or os.path.isfile(os.path.join(base, "__main__.py"))):
                missing.append(f"{doc}: python -m {module}")
    assert not missing, "documents give commands of modules that do not exist:\n" + "\n".join(sorted(missing))
