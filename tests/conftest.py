import os

os.environ.setdefault("XLA_FLAGS", "--xla_cpu_multi_thread_eigen=false")
os.environ.setdefault("JAX_PLATFORMS", "cpu")

import pytest

from airhockey_jax.config import EnvConfig
from airhockey_jax.env import AirHockeyEnv


@pytest.fixture(scope="session")
def env_cfg():
    return EnvConfig()


@pytest.fixture(scope="session")
def env(env_cfg):
    return AirHockeyEnv(env_cfg)
