"""A run's configuration: Hydra's config tree -> validated dataclasses (before any compile).

`build_run_config(dict)` turns the resolved Hydra tree into a `RunConfig` and raises
`ConfigError` with the offending key for unknown keys, wrong types and bad values, and builds
each condition's `TaskParams` and encoder ranges (which validates puck starts and speed ranges).
"""

from __future__ import annotations

import dataclasses
import math
import os
import typing
from typing import Any, Dict, Optional, Tuple

import jax
import jax.numpy as jnp

from airhockey_jax.agent import encoder as enc
from airhockey_jax.agent import readout as ro
from airhockey_jax.agent import sensor as sensor_lib
from airhockey_jax.agent.sensor import SensorConfig
from airhockey_jax import catalogue
from airhockey_jax.catalogue import conf_dir, experiments
from airhockey_jax.config import LANE_RULE_FIELDS, AgentConfig, ConfigError, EnvConfig, ReadoutConfig
from airhockey_jax.env import make_task
from airhockey_jax.logger import LOGGERS
from airhockey_jax.train import Condition, TrainConfig


class _Overrides:
    def set_fields(self) -> Dict[str, Any]:
        return {k: v for k, v in dataclasses.asdict(self).items() if v is not None}

    def merged(self, other: "ReadoutOverrides") -> "ReadoutOverrides":
        """These overrides with `other`'s set fields on top."""
        return dataclasses.replace(self, **other.set_fields())


_READOUT_TYPES = typing.get_type_hints(ReadoutConfig)
ReadoutOverrides = dataclasses.make_dataclass(
    "ReadoutOverrides", [(name, Optional[_READOUT_TYPES[name]], None) for name in LANE_RULE_FIELDS],
    bases=(_Overrides,), frozen=True, namespace={"__module__": __name__})
ReadoutOverrides.__doc__ = """A condition's own learning-rule settings, one optional field per
name of `config.LANE_RULE_FIELDS` (the fields a lane may vary, `readout.RuleParams`); None keeps
the run's `agent.readout` value, and the rest of `agent.readout` fixes the program."""


@dataclasses.dataclass(frozen=True)
class ReadoutVariant:
    """A learner variant: every condition of the run is run once per variant, as its own lanes of
    the same program, named `<condition>@<variant>`."""

    name: str = "default"
    readout: ReadoutOverrides = ReadoutOverrides()


@dataclasses.dataclass(frozen=True)
class ConditionConfig:
    """A puck start distribution (robot frame; see `env.TaskParams`) and, optionally, the
    condition's own learning-rule settings."""

    name: str = "stationary"
    x_m: float = 1.0
    y_m: float = 0.0
    x_window_m: float = 0.0
    speed_min_mps: float = 0.0
    speed_max_mps: float = 0.0
    heading_deg: float = -90.0  # launch direction, 0 = +x (away from the robot), -90 = toward -y
    panel: str = ""  # Fig. 2c panel this condition is drawn in ("" = the run's name)
    readout: ReadoutOverrides = ReadoutOverrides()
    # the observation model (agent/sensor.py): Gaussian noise on the puck's observed position (m)
    # and velocity (m/s), and the observation's delay in control steps; 0: the paper's exact,
    # immediate observations
    sensor_position_noise_m: float = 0.0
    sensor_velocity_noise_mps: float = 0.0
    sensor_delay_steps: int = 0


@dataclasses.dataclass(frozen=True)
class DistributedConfig:
    """Several hosts: one process per host, all running the same command.

    Under Slurm or Open MPI `enabled: true` is enough (JAX detects the rest); otherwise give the
    coordinator's host:port, the number of processes and this process's id.
    """

    enabled: bool = False
    coordinator_address: Optional[str] = None
    num_processes: Optional[int] = None
    process_id: Optional[int] = None


@dataclasses.dataclass(frozen=True)
class RunConfig:
    name: str = "default"
    seed: int = 0  # reservoir seed s of the run uses fold_in(key(seed), s)
    n_seeds: int = 2
    n_episodes: int = 100
    chunk_episodes: int = 50  # checkpoint and progress granularity; does not change results
    eval_episodes: int = 4  # per condition and seed, before and after training
    auto_reset: bool = True  # a seed starts its next update as soon as its trials end (same results, faster)
    conditions: Tuple[ConditionConfig, ...] = (ConditionConfig(),)
    # non-empty: the conditions are replaced by conditions x variants (variant-major), each named
    # `<condition>@<variant>`, and this is emptied: a saved config lists the expanded conditions
    readout_variants: Tuple[ReadoutVariant, ...] = ()
    n_devices: int = 0  # devices to shard the lanes over; 0 = all visible (results do not depend on it)
    distributed: DistributedConfig = DistributedConfig()
    # JAX's persistent compilation cache for the sweep's programs (None: off). Same results;
    # a rerun, a resume or a run that differs only in values (seed, condition values,
    # readout values) loads its programs instead of compiling them
    compilation_cache_dir: Optional[str] = "outputs/.jax_cache"
    logger: str = "none"  # live curves per chunk: none, tensorboard or wandb (airhockey_jax.logger; results do not depend on it)
    env: EnvConfig = EnvConfig()
    agent: AgentConfig = AgentConfig()

    def __post_init__(self):
        if self.readout_variants:
            names = [v.name for v in self.readout_variants]
            if len(set(names)) != len(names) or any(not n or "@" in n for n in names):
                raise ConfigError(f"readout_variants need unique, non-empty names without '@', got {names}")
            expanded = tuple(dataclasses.replace(c, name=f"{c.name}@{v.name}", readout=c.readout.merged(v.readout))
                             for v in self.readout_variants for c in self.conditions)
            object.__setattr__(self, "conditions", expanded)
            object.__setattr__(self, "readout_variants", ())

    def train_config(self) -> TrainConfig:
        sensor = SensorConfig(max_delay_steps=max((c.sensor_delay_steps for c in self.conditions), default=0),
                              noisy=any(c.sensor_position_noise_m > 0 or c.sensor_velocity_noise_mps > 0
                                        for c in self.conditions))
        return TrainConfig(env=self.env, agent=self.agent, n_episodes=self.n_episodes, auto_reset=self.auto_reset,
                           sensor=sensor)

    def validate(self) -> None:
        self.train_config().validate()
        if self.n_devices < 0:
            raise ConfigError(f"n_devices must be >= 0, got {self.n_devices}")
        if self.logger not in LOGGERS:
            raise ConfigError(f"logger must be one of {sorted(LOGGERS)}, got {self.logger!r}")
        for name in ("n_seeds", "eval_episodes"):
            if getattr(self, name) < 1:
                raise ConfigError(f"{name} must be >= 1, got {getattr(self, name)}")
        k = self.agent.readout.trials_per_update
        if self.chunk_episodes < k or self.chunk_episodes % k or self.n_episodes % self.chunk_episodes:
            raise ConfigError(f"chunk_episodes ({self.chunk_episodes}) must be a multiple of trials_per_update "
                              f"({k}) and divide n_episodes ({self.n_episodes})")
        if not self.conditions:
            raise ConfigError("at least one condition is required")
        names = [c.name for c in self.conditions]
        if len(set(names)) != len(names):
            raise ConfigError(f"condition names must be unique, got {names}")
        for c in self.conditions:
            task_of(self, c)
            readout_of(self, c)
            if min(c.sensor_position_noise_m, c.sensor_velocity_noise_mps, c.sensor_delay_steps) < 0:
                raise ConfigError(f"condition {c.name!r}: sensor noise and delay must be >= 0, got "
                                  f"{c.sensor_position_noise_m} m, {c.sensor_velocity_noise_mps} m/s, "
                                  f"{c.sensor_delay_steps} steps")


def task_of(run: RunConfig, c: ConditionConfig):
    try:
        return make_task(run.env, x_m=c.x_m, y_m=c.y_m, x_window_m=c.x_window_m, speed_min_mps=c.speed_min_mps,
                         speed_max_mps=c.speed_max_mps, heading_rad=math.radians(c.heading_deg))
    except ConfigError as e:
        raise ConfigError(f"condition {c.name!r}: {e}") from None


def readout_of(run: RunConfig, c: ConditionConfig) -> ReadoutConfig:
    """The run's readout config with the condition's overrides, validated."""
    cfg = dataclasses.replace(run.agent.readout, **c.readout.set_fields())
    try:
        cfg.validate()
    except ConfigError as e:
        raise ConfigError(f"condition {c.name!r}: {e}") from None
    return cfg


def conditions_pytree(run: RunConfig) -> Condition:
    """All conditions stacked along a leading axis (for vmap)."""
    conds = [Condition(task=task_of(run, c), encoder=enc.make_params(run.agent.encoder, run.env.table, c.speed_max_mps,
                                                           c.speed_min_mps, math.radians(c.heading_deg)),
                       rule=ro.rule_params(readout_of(run, c)),
                       sensor=sensor_lib.make_params(c.sensor_position_noise_m, c.sensor_velocity_noise_mps,
                                                     c.sensor_delay_steps))
             for c in run.conditions]
    return jax.tree.map(lambda *xs: jnp.stack(xs), *conds)


def _convert(tp, value, path: str):
    origin = typing.get_origin(tp)
    if dataclasses.is_dataclass(tp):
        if not isinstance(value, dict):
            raise ConfigError(f"{path} must be a mapping, got {value!r}")
        return from_dict(tp, value, path)
    if origin is tuple:
        args = typing.get_args(tp)
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{path} must be a list, got {value!r}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_convert(args[0], v, f"{path}[{i}]") for i, v in enumerate(value))
        if len(args) != len(value):
            raise ConfigError(f"{path} must have {len(args)} entries, got {len(value)}")
        return tuple(_convert(a, v, f"{path}[{i}]") for i, (a, v) in enumerate(zip(args, value)))
    if origin is typing.Union:  # Optional[x]
        if value is None:
            return None
        return _convert([a for a in typing.get_args(tp) if a is not type(None)][0], value, path)
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{path} must be a number, got {value!r}")
        if not math.isfinite(value):
            raise ConfigError(f"{path} must be a finite number, got {value!r}")
        return float(value)
    if tp is int:
        if isinstance(value, bool) or not (isinstance(value, int) or (isinstance(value, float) and value.is_integer())):
            raise ConfigError(f"{path} must be an integer, got {value!r}")
        return int(value)
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{path} must be true or false, got {value!r}")
        return value
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"{path} must be a string, got {value!r}")
        return value
    return value


def from_dict(cls, data: Dict[str, Any], path: str = ""):
    """Build dataclass `cls` from a nested dict; unknown keys and wrong types raise ConfigError."""
    hints = typing.get_type_hints(cls)
    fields = {f.name for f in dataclasses.fields(cls)}
    key = lambda k: f"{path}.{k}" if path else k  # agent.readout.learning_rate, conditions[0].x_m
    unknown = sorted(set(data) - fields)
    if unknown:
        raise ConfigError(f"unknown config key(s) {[key(k) for k in unknown]}; valid keys here: {sorted(fields)}")
    kwargs = {k: _convert(hints[k], v, key(k)) for k, v in data.items()}
    return cls(**kwargs)


def compose(overrides) -> Tuple[Dict[str, Any], str]:
    """(resolved config tree, output directory) of Hydra command-line overrides such as
    `+experiment=paper n_seeds=3 hydra.run.dir=outputs/x`; ConfigError, in one line, for an
    unknown experiment, key or a malformed override. Writes nothing."""
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir
    from hydra.errors import HydraException
    from omegaconf import OmegaConf, open_dict
    from omegaconf.errors import OmegaConfBaseException

    for o in overrides:
        name = o.split("=", 1)[1] if o.startswith("+experiment=") else None
        if name is not None and name not in experiments():
            raise ConfigError(f"unknown experiment {name!r}; known: {experiments()}")
    try:
        with initialize_config_dir(config_dir=conf_dir(), version_base=None):
            cfg = hydra_compose(config_name="config", overrides=list(overrides), return_hydra_config=True)
        out_dir = str(cfg.hydra.run.dir)
        with open_dict(cfg):
            del cfg["hydra"]
        data = OmegaConf.to_container(cfg, resolve=True)
    except (HydraException, OmegaConfBaseException) as e:
        raise ConfigError(" ".join(str(e).split())) from None
    return data, out_dir


def build_run_config(data: Dict[str, Any]) -> RunConfig:
    data = dict(data)
    data.pop("hydra", None)
    if isinstance(data.get("conditions"), (list, tuple)):  # declared names -> their fields
        data["conditions"] = catalogue.expand(list(data["conditions"]))
    run = from_dict(RunConfig, data)
    run.validate()
    if run.compilation_cache_dir:  # absolute, so a report run from elsewhere finds the run's cache
        cache = os.path.abspath(os.path.expanduser(run.compilation_cache_dir))
        if os.path.exists(cache) and not os.path.isdir(cache):
            raise ConfigError(f"compilation_cache_dir {run.compilation_cache_dir!r} is a file, not a directory")
        run = dataclasses.replace(run, compilation_cache_dir=cache)
    # the "auto" physics choices made for this machine, so the run's recorded config names them
    return dataclasses.replace(run, env=run.env.resolve(jax.default_backend()))


def to_dict(obj) -> Dict[str, Any]:
    """Plain nested dict (tuples as lists) of a dataclass, for YAML/JSON."""

    def conv(x):
        if dataclasses.is_dataclass(x):
            return {f.name: conv(getattr(x, f.name)) for f in dataclasses.fields(x)}
        if isinstance(x, tuple):
            return [conv(v) for v in x]
        return x

    return conv(obj)
