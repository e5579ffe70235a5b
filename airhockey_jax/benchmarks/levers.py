"""The speed levers (`experiments/benchmarks/levers.md`): each an `agent` benchmark in its own
process (so XLA flags can differ), and the kernel count of one compiled physics substep."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time

import jax
import jax.numpy as jnp

from airhockey_jax.config import EnvConfig
from airhockey_jax.task.env import AirHockeyEnv

# (name, config overrides, extra XLA flags): each lever on top of the previous ones unless noted,
# all on LEVER_BASE: MJX's JAX backend unless a variant names another (the default is "auto")
LEVER_BASE = ["env.mjx_impl=jax"]
CB_ALL = "--xla_gpu_enable_command_buffer=FUSION,CUBLAS,CUBLASLT,CUSTOM_CALL,CUDNN,CONDITIONAL,WHILE"
CB_CONC = "--xla_gpu_command_buffer_scheduling_mode=CONCURRENT"
_L0 = ["auto_reset=false", "env.table.solver_iterations=2", "agent.reservoir.scan_unroll=1", "env.table.mjx_ls_iterations=4"]
_L3 = ["auto_reset=true", "env.table.solver_iterations=1", "agent.reservoir.scan_unroll=20", "env.table.mjx_ls_iterations=4"]
_L7 = _L3[:3] + ["env.table.mjx_ls_iterations=1"]
_FUSED = ["env.table.fuse_static_bodies=true"]
_PYR = _FUSED + ["env.table.cone=pyramidal", "env.table.rim_friction=1.0"]
_WARP = ["env.mjx_impl=warp"]
_PLANAR = _FUSED + ["env.mjx_impl=planar"]
LEVERS = (
    ("fixed schedule, solver 2 iterations, reservoir loop rolled (the first configuration)", _L0, ""),
    ("+ auto-reset", ["auto_reset=true"] + _L0[1:], ""),
    ("+ solver 1 iteration", _L3[:2] + ["agent.reservoir.scan_unroll=1", "env.table.mjx_ls_iterations=4"], ""),
    ("+ reservoir unrolled x20", _L3, ""),
    ("+ substeps unrolled x2", _L3 + ["env.substep_unroll=2"], ""),
    ("+ command buffers incl. WHILE/CONDITIONAL (no substep unroll)", _L3, CB_ALL),
    ("command buffers off (no substep unroll)", _L3, "--xla_gpu_enable_command_buffer="),
    ("+ MJX linesearch 1 iteration (no substep unroll)", _L7, ""),
    ("+ MJX linesearch 1 iteration and substeps unrolled x4", _L7 + ["env.substep_unroll=4"], ""),
    ("+ MJX linesearch 1 iteration, static bodies not fused (the defaults before fusing)", _L7 + ["env.table.fuse_static_bodies=false"], ""),
    ("+ static bodies fused (the default since)", _L7 + ["env.table.fuse_static_bodies=true"], ""),
    ("+ pyramidal cone, rim friction 1", _L7 + _PYR, ""),
    ("+ pyramidal cone, rim friction 1, no warm start", _L7 + _PYR + ["env.table.warmstart=false"], ""),
    ("+ pyramidal cone, rim friction 1, substeps unrolled x4", _L7 + _PYR + ["env.substep_unroll=4"], ""),
    ("static bodies fused, command buffers scheduled concurrently", _L7 + ["env.table.fuse_static_bodies=true"], CB_CONC),
    ("+ pyramidal cone, rim friction 1, concurrent command buffers", _L7 + _PYR, CB_CONC),
    ("+ pyramidal cone, concurrent command buffers incl. WHILE/CONDITIONAL, loops unrolled", _L7 + _PYR,
     CB_ALL + " " + CB_CONC + " --xla_gpu_command_buffer_unroll_loops=true"),
    ("MJX Warp backend (elliptic cone, the reference's rim), static bodies fused", _L7 + _FUSED + _WARP, ""),
    ("+ Warp backend, contact pool for 160 lanes (not 8192)", _L7 + _FUSED + _WARP + ["env.warp_max_lanes=160"], ""),
    ("+ Warp backend, substeps unrolled x4", _L7 + _FUSED + _WARP + ["env.substep_unroll=4"], ""),
    ("physics/planar/: MJX's step ported to this model, one Pallas kernel a substep (elliptic cone)", _L7 + _PLANAR + ["env.planar_kernel=substep"], ""),
    ("physics/planar/ as elementwise XLA ops (no kernel)", _L7 + _PLANAR + ["env.planar_kernel=xla"], ""),
    ("physics/planar/, one Pallas kernel a control step (controller and 20 substeps)", _L7 + _PLANAR + ["env.planar_kernel=control_step"], ""),
    ("+ physics/planar/ control-step kernel, pyramidal cone, rim friction 1", _L7 + _PLANAR + _PYR[1:] + ["env.planar_kernel=control_step"], ""),
    ("+ physics/planar/ kernel a substep, substeps unrolled x20", _L7 + _PLANAR + ["env.planar_kernel=substep", "env.substep_unroll=20"], ""),
)


def bench_levers(lanes: int, n_updates: int, n_neurons: int, only=None):
    """Run each lever variant as `benchmarks agent` in a fresh process; returns rows."""
    rows = []
    for i, (name, overrides, flags) in enumerate(LEVERS):
        if only and i not in only:
            continue
        with tempfile.TemporaryDirectory() as tmp:
            out = os.path.join(tmp, "r.json")
            cmd = [sys.executable, "-m", "airhockey_jax.benchmarks", "agent", "--no-baselines", "--lanes", str(lanes),
                   "--updates", str(n_updates), "--neurons", str(n_neurons), "--json", out]
            for o in LEVER_BASE + list(overrides):
                cmd += ["--set", o]
            env = dict(os.environ, XLA_FLAGS=(os.environ.get("XLA_FLAGS", "") + " " + flags).strip())
            t0 = time.perf_counter()
            proc = subprocess.run(cmd, env=env, capture_output=True, text=True)
            row = {"variant": name, "xla_flags": flags, "overrides": overrides, "process_s": time.perf_counter() - t0}
            if proc.returncode == 0:
                r = json.load(open(out))["rows"][0]
                row.update(s_per_update=r["s_per_update"], compile_s=r["compile_s"], lower_s=r["lower_s"],
                           first_call_s=r["first_call_s"], agent_steps_per_s=r["agent_steps_per_s"])
            else:
                row["error"] = proc.stderr.strip().splitlines()[-1] if proc.stderr.strip() else f"rc {proc.returncode}"
        rows.append(row)
        print(json.dumps(row), flush=True)
    return rows


_NOT_KERNELS = {"parameter", "constant", "get-tuple-element", "tuple", "bitcast"}


def substep_kernels(cfg: EnvConfig, lanes: int) -> dict:
    """Kernels of one compiled substep (controller + `mjx.step`) and of `mjx.step` alone at
    `lanes` lanes: the instructions of the compiled entry computation that launch work."""
    import re

    env = AirHockeyEnv(cfg)
    _, state = env.reset_to(jnp.array([1.0, 0.45]), jnp.array([0.0, -1.2]))
    batch = jax.tree.map(lambda x: jnp.broadcast_to(x, (lanes,) + x.shape), state)

    def count(fn):
        text = jax.jit(jax.vmap(fn)).lower(batch).compile().as_text()
        entry = text[text.index("ENTRY"):]
        entry = entry[:entry.index("\n}")]
        ops = (re.search(r"= \S+ ([\w-]+)\(", line) for line in entry.splitlines()[1:])
        return sum(1 for m in ops if m and m.group(1) not in _NOT_KERNELS)

    command = lambda s: (s.qd_filt, s.qd_filt, s.qd_filt)  # stand-ins: the commands are the loop's inputs
    physics = lambda s: env.physics.physics_step(s.physics, s.qd_filt).qpos
    return {"substep_kernels": count(lambda s: env.physics.substep((s.physics, s.qd_filt), command(s))[0]),
            "mjx_step_kernels": count(physics)}


