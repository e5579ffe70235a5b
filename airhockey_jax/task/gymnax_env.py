"""The air-hockey task as a gymnax environment, for the JAX RL ecosystem's learners.

    from airhockey_jax.task.gymnax_env import make
    env, env_params = make("speed_0.7-0.9")                      # a condition of conf/conditions.yaml
    obs, state = env.reset(key, env_params)
    obs, state, reward, terminated, truncated, info = env.step(key, state, action, env_params)

`env` is a `gymnax.environments.environment.Environment` over this project's task (`task/env.py`:
the same physics, motion primitives, reward Eq. 2 and episode end), so gymnax's auto-reset,
wrappers and any learner that drives a gymnax environment run on it, under `jit` and `vmap`:

- actions `Discrete(2)`: 0 = the home primitive, 1 = the forward primitive (paper, Methods);
- observations `Box(6,)`, float32: the paper's six observed variables in the robot frame,
  (x_p, y_p, v_x, v_y, x_ee, y_ee) in m and m/s, within the bounds of `observation_bounds`;
- `terminated`: Eq. 2's success, the puck unreachable (in a goal, or beyond the arm's workspace
  and moving away too slowly to coast to the success line) or the physics no longer finite
  (`info["finite"]` False); `truncated`: the time limit, `env.time_limit_s` /
  `env.control_dt_s` control steps (`EnvParams.max_steps_in_episode`);
- `info`: Eq. 2's `success`, the mallet-puck distance `distance_m`, `finite`, and `valid_action`
  (False for a traced action outside {0, 1}, which is not taken: the running primitive goes on).

The dynamics are deterministic: `step`'s key is used only by gymnax's auto-reset, which draws
the next puck start from the condition (`AirHockeyEnv.sample_puck`). gymnax is an optional
dependency: `pip install -e ".[gymnax]"`.
"""

from __future__ import annotations

from typing import Any, Dict, Tuple

import jax
import jax.numpy as jnp
import numpy as np

try:  # the optional dependency: pip install -e ".[gymnax]"
    from flax import struct
    from gymnax.environments import environment, spaces
except ImportError as e:
    raise ImportError(f'airhockey_jax.task.gymnax_env needs gymnax: pip install -e ".[gymnax]" ({e})') from e

from airhockey_jax.catalogue import expand
from airhockey_jax.config import ConditionConfig, ConfigError, EnvConfig, from_dict, to_dict
from airhockey_jax.physics import check_backend
from airhockey_jax.physics.geometry import check_condition_start, table_bounds_robot
from airhockey_jax.task import env as task_env


@struct.dataclass
class EnvParams(environment.EnvParams):
    """gymnax's parameters: the condition's puck start distribution and the time limit (control
    steps); the physics and primitives are the environment's, fixed when it is made."""

    task: task_env.TaskParams = None
    max_steps_in_episode: int = 100


@struct.dataclass
class EnvState(environment.EnvState):
    """gymnax's state: the task's (`task.env.EnvState`) and `time`, the control steps since reset."""

    sim: task_env.EnvState


def arm_speed_bound_mps(cfg: EnvConfig) -> float:
    """An upper bound on the end effector's speed (m/s) at the joint velocity limits: joint i
    turns the tip at radius at most the sum of the links beyond it, so
    |v_ee| <= sum_i qdot_max_i sum_{j >= i} L_j."""
    links, limits = cfg.arm.link_lengths_m, cfg.arm.joint_velocity_limit_radps
    return float(sum(w * sum(links[i:]) for i, w in enumerate(limits)))


def observation_bounds(cfg: EnvConfig, condition: ConditionConfig,
                       speed_margin: float = 1.25) -> Tuple[np.ndarray, np.ndarray]:
    """(low, high), each (6,), of the observation space, robot frame.

    Velocity: a strike by a mallet moving at u adds at most 2 u to the puck's speed (restitution
    at most 1, the mallet far heavier); the rims and the table's damping only slow it. With u the
    arm's speed bound times `speed_margin` (the PD controller overshoots its commanded velocity:
    up to 1.17x the joint limits under random policies, 256 episodes a condition) each component
    is within the condition's fastest start plus 2 u (random policies reach 2.2 m/s of 9-11).
    Puck position: the playing area, widened along x by one control step at that speed (the puck
    is observed once beyond a goal line, then the episode ends). End effector: the arm's reach.
    """
    x_lo, x_hi, y_lo, y_hi = table_bounds_robot(cfg.table)
    v = max(condition.speed_max_mps, *condition.speeds_mps, 0.0) + \
        2.0 * arm_speed_bound_mps(cfg) * speed_margin
    dx = v * cfg.control_dt_s
    reach = cfg.arm.reach_m
    low = np.array([x_lo - dx, y_lo, -v, -v, -reach, -reach], np.float32)
    high = np.array([x_hi + dx, y_hi, v, v, reach, reach], np.float32)
    return low, high


def env_params(cfg: EnvConfig, condition: ConditionConfig, speed_slots: int = 1) -> EnvParams:
    """A condition's gymnax parameters: its puck starts (speed sets padded to `speed_slots`, so
    conditions stack) and the config's time limit in control steps."""
    return EnvParams(task=task_env.task_params(cfg, condition, max(speed_slots, len(condition.speeds_mps), 1)),
                     max_steps_in_episode=cfg.max_steps)


class AirHockeyGymnax(environment.Environment[EnvState, EnvParams]):
    """gymnax `Environment` over `task.env.AirHockeyEnv` (the task's physics and primitives, built
    once from a validated `EnvConfig`) with one condition's parameters as its defaults; `make`
    validates both and builds it."""

    def __init__(self, cfg: EnvConfig, condition: ConditionConfig):
        super().__init__()
        self.sim = task_env.AirHockeyEnv(cfg)
        self.cfg = self.sim.cfg
        self.condition = condition
        self._low, self._high = observation_bounds(self.cfg, condition)
        self._params = env_params(self.cfg, condition)

    @property
    def default_params(self) -> EnvParams:
        """The condition's puck starts and the config's time limit."""
        return self._params

    def step_env(self, key, state: EnvState, action, params: EnvParams):
        del key  # deterministic dynamics
        obs, sim, reward, _, info = self.sim.step(state.sim, action, params.task)
        extras = {"success": info.success, "distance_m": info.distance_m, "finite": info.finite,
                  "valid_action": info.valid_action}
        return obs, EnvState(time=sim.step, sim=sim), reward, info.terminated, extras

    def reset_env(self, key, params: EnvParams):
        obs, sim = self.sim.reset(key, params.task)
        return obs, EnvState(time=sim.step, sim=sim)

    def observe(self, key, state: EnvState, action, params: EnvParams):
        del key, action, params
        return self.sim.observation(state.sim)

    def is_terminated(self, state: EnvState, params: EnvParams):
        """Eq. 2's success, the puck unreachable, or the physics not finite (`task.env`)."""
        return self.sim.terminated(state.sim)

    @property
    def name(self) -> str:
        return "AirHockey-v0"

    @property
    def num_actions(self) -> int:
        return 2

    def action_space(self, params: EnvParams | None = None):
        return spaces.Discrete(2)

    def observation_space(self, params: EnvParams | None = None):
        return spaces.Box(jnp.asarray(self._low), jnp.asarray(self._high), (6,), jnp.float32)


def _merged(base: Dict[str, Any], overrides: Dict[str, Any], path: str = "env") -> Dict[str, Any]:
    out = dict(base)
    for k, v in overrides.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = _merged(out[k], v, f"{path}.{k}")
        else:
            out[k] = v
    return out


def env_config(**overrides) -> EnvConfig:
    """The validated `EnvConfig` of the run config's `env.*` keys given as keywords, a nested
    config as a mapping (`time_limit_s=1.0, primitives={"duration_s": 0.45}`), resolved for the
    default backend; ConfigError for an unknown key or a bad value."""
    cfg = from_dict(EnvConfig, _merged(to_dict(EnvConfig()), overrides), "env")
    cfg.validate()
    cfg = cfg.resolve(jax.default_backend())
    check_backend(cfg)
    return cfg


def condition_config(condition) -> ConditionConfig:
    """A condition as the sweep reads it: a name of `conf/conditions.yaml`, `{like: NAME, ...}` or
    a mapping of `config.ConditionConfig`'s fields."""
    if not isinstance(condition, (str, dict)):
        raise ConfigError(f"condition must be a declared name or a mapping, got {condition!r}")
    return from_dict(ConditionConfig, expand([condition])[0], "condition")


def make(condition, **overrides) -> Tuple[AirHockeyGymnax, EnvParams]:
    """(env, env_params) of a condition (a name of `conf/conditions.yaml`, or a mapping as in
    `condition_config`) on the environment `env_config(**overrides)`. Everything is checked here,
    before anything is compiled: ConfigError names an unknown condition or key, a bad value or a
    puck start off the table."""
    cfg = env_config(**overrides)
    c = condition_config(condition)
    check_condition_start(cfg.table, c)
    env = AirHockeyGymnax(cfg, c)
    return env, env.default_params


