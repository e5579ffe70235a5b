import os

# the tests' programs compile as the sweep's do on the CPU (`RunConfig.xla_cpu_fusion_emitters`),
# but at LLVM's optimisation level 0 and without XLA's two loop-invariant passes (hoisting and
# constant sinking out of and into while loops): the suite is mostly compiling, which that
# shortens (test_trainer and test_env: HLO passes 29.0 -> 21.3 s, LLVM 24.7 -> 21.8 s); the tests
# check what the programs compute, and a test comparing two forms bit for bit compiles them at
# level 1 (`tiny.BIT_FOR_BIT`), where their multiply-adds contract alike
os.environ.setdefault("XLA_FLAGS", "--xla_cpu_multi_thread_eigen=false --xla_cpu_use_fusion_emitters=false "
                      "--xla_backend_optimization_level=0 "
                      "--xla_disable_hlo_passes=while-loop-invariant-code-motion,while-loop-constant-sinking")
os.environ.setdefault("JAX_PLATFORMS", "cpu")

import dataclasses
import tempfile

import pytest


def pytest_configure(config):
    """Tests compile many small programs that are the same computation built anew; a persistent
    compilation cache lets each be compiled once per pytest run. Not in xdist's controller, which
    runs no test: it imports no JAX, so its workers start without waiting for that import."""
    if getattr(config.option, "numprocesses", None) and not hasattr(config, "workerinput"):
        return
    import jax

    jax.config.update("jax_compilation_cache_dir", os.path.join(tempfile.gettempdir(), "airhockey_jax_test_xla_cache"))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)


@pytest.fixture(scope="module")
def tiny():
    """The plumbing tests' tiny run (tiny.py), its trainer functions and stacked conditions."""
    from tiny import tiny_run

    from airhockey_jax.train import conditions_pytree, make_train

    run = tiny_run()
    return run, make_train(run.train_config()), conditions_pytree(run)


@pytest.fixture(scope="package")
def env_cfg():
    from airhockey_jax.config import EnvConfig

    return EnvConfig()


@pytest.fixture(scope="package")
def env(env_cfg):
    from airhockey_jax.task.env import AirHockeyEnv

    return AirHockeyEnv(env_cfg)


@pytest.fixture(scope="package")
def mjx_env(env_cfg):
    """The default table stepped by MJX's JAX pipeline: the reference the other backends meet."""
    from airhockey_jax.task.env import AirHockeyEnv

    return AirHockeyEnv(dataclasses.replace(env_cfg, mjx_impl="jax"))
