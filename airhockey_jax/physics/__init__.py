"""The table's physics: our MJCF (`table.py`) and the implementations of its step behind one
interface (`backend.Backend`), chosen by name from `BACKENDS` (`EnvConfig.mjx_impl`).

    backend = make_backend(cfg, mj_model, data0)   # cfg.mjx_impl already resolved (no "auto")
    state = backend.init(qpos, qvel)               # a PhysicsState at rest or moving
    state, qd_filt = backend.control_step(state, qd_filt, command)   # 20 substeps at 1 kHz

A backend is registered here by name and module path only, so reading the names (a run's
validation, `check_backend`) imports no physics code; adding a backend is one entry in `BACKENDS`.
"""

from __future__ import annotations

import contextlib
import importlib
import io

from airhockey_jax.config import ConfigError, EnvConfig

# name -> "module:class" of its `backend.Backend` implementation
BACKENDS = {
    "jax": "airhockey_jax.physics.mjx_backends:MjxBackend",      # MJX's JAX pipeline, every platform
    "warp": "airhockey_jax.physics.mjx_backends:WarpBackend",    # MJX's MuJoCo Warp kernels (warp-lang)
    "planar": "airhockey_jax.physics.planar.backend:PlanarBackend",  # physics/planar/: MJX's step for this model
}


def import_mjx():
    """`mujoco.mjx`, imported without the line MJX prints for each optional backend that is not
    installed ("Failed to import warp"): every module of the package imports MJX through this."""
    with contextlib.redirect_stdout(io.StringIO()):
        from mujoco import mjx
    return mjx


def check_backend(cfg: EnvConfig) -> None:
    """ConfigError unless `cfg.mjx_impl` names a registered backend that this machine can run
    (Warp needs NVIDIA Warp installed)."""
    if cfg.mjx_impl not in BACKENDS:
        names = [repr(n) for n in BACKENDS]
        raise ConfigError(f"mjx_impl must be {', '.join(names[:-1])} or {names[-1]}, got {cfg.mjx_impl!r}")
    if cfg.mjx_impl == "warp":
        import_mjx()
        from mujoco.mjx.warp import WARP_INSTALLED

        if not WARP_INSTALLED:
            raise ConfigError("mjx_impl=warp needs NVIDIA Warp: pip install warp-lang")


def make_backend(cfg, mj_model, data0):
    """The registered backend for `cfg.mjx_impl` (an `EnvConfig` whose "auto" choices are made,
    `EnvConfig.resolve`) on the compiled model `mj_model`; `data0` is plain MuJoCo's data at the
    arm's start posture after `mj_forward` (its M(q) and bias forces start every episode)."""
    check_backend(cfg)
    module, name = BACKENDS[cfg.mjx_impl].split(":")
    return getattr(importlib.import_module(module), name)(cfg, mj_model, data0)
