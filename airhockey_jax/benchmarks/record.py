"""What a benchmark record names: the device, the measured code's commit, the date, the versions."""

from __future__ import annotations

import json
import os
import platform
import subprocess
import time

import jax


def device() -> str:
    d = jax.devices()[0]
    return f"{d.platform}:{getattr(d, 'device_kind', '')} ({os.cpu_count()} CPU cores)"


def commit() -> str:
    """HEAD's short hash, with "-dirty" when the tracked files differ from it (a copied tree
    with a stale .git reads as dirty rather than as that commit)."""
    here = os.path.dirname(os.path.abspath(__file__))
    try:
        git = lambda *a: subprocess.run(["git", *a], capture_output=True, text=True, cwd=here).stdout.strip()
        head = git("rev-parse", "--short", "HEAD")
        if not head:
            return "unknown"
        return head + ("-dirty" if git("status", "--porcelain", "--untracked-files=no") else "")
    except OSError:
        return "unknown"


def meta(args, **extra) -> dict:
    """The record's header: mode, device, commit, date, versions, overrides and XLA flags."""
    return {"mode": args.mode, "device": device(), "commit": commit(), "date": time.strftime("%Y-%m-%d"),
            "jax": jax.__version__, "python": platform.python_version(), "steps_per_lane": args.steps,
            "overrides": args.set, "xla_flags": os.environ.get("XLA_FLAGS", ""), **extra}


def write_json(path, header, rows) -> None:
    """The record as JSON (atomic), when a path is given."""
    if path:
        from airhockey_jax.running.rundir import atomic_write

        atomic_write(path, json.dumps({"meta": header, "rows": rows}, indent=1))
