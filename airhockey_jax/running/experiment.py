"""A run's configuration: Hydra's config tree -> validated dataclasses (before any compile).

`compose(overrides)` resolves Hydra's tree (the dataclasses' defaults, stored in Hydra's
ConfigStore, under `conf/config.yaml` and an experiment); `build_run_config(dict)` turns it into
a `config.RunConfig` and raises `ConfigError` with the offending key for unknown keys, wrong
types and bad values (puck starts, speed ranges, rule settings). Of the physics it imports the
backend registry's names and the table's geometry only: validating a config compiles and loads
nothing.
"""

from __future__ import annotations

import dataclasses
import os
import re
from typing import Any, Dict, Tuple

import jax

from airhockey_jax import catalogue
from airhockey_jax.catalogue import conf_dir, experiments
from airhockey_jax.config import ConfigError, RunConfig, from_dict, to_dict
from airhockey_jax.physics import check_backend
from airhockey_jax.physics.geometry import check_condition_start
from airhockey_jax.running.logger import LOGGERS


DEFAULTS_NODE = "run_defaults"  # the ConfigStore entry first in conf/config.yaml's defaults list


def store_defaults() -> None:
    """Store every dataclass default of `RunConfig` (as `to_dict(RunConfig())`) in Hydra's
    ConfigStore as `DEFAULTS_NODE`: declared once, in `config.py`; `conf/config.yaml` lists it
    first and the experiments override it. Storing it again replaces the same node."""
    from hydra.core.config_store import ConfigStore

    ConfigStore.instance().store(name=DEFAULTS_NODE, node=to_dict(RunConfig()))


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
    store_defaults()
    try:
        with initialize_config_dir(config_dir=conf_dir(), version_base=None):
            cfg = hydra_compose(config_name="config", overrides=[_quoted_path(o) for o in overrides],
                                return_hydra_config=True)
        out_dir = str(cfg.hydra.run.dir)
        with open_dict(cfg):
            del cfg["hydra"]
        data = OmegaConf.to_container(cfg, resolve=True)
    except (HydraException, OmegaConfBaseException) as e:
        message = " ".join(str(e).split())
        unknown = re.match(r"Could not override '([^']+)'", message)
        if unknown:  # Hydra's advice (append the key with +) would only hide the typo
            message = f"unknown config key {unknown.group(1)!r}" + _did_you_mean(unknown.group(1))
        raise ConfigError(message) from None
    return data, out_dir


def _quoted_path(override: str) -> str:
    """`hydra.run.dir=PATH` with PATH quoted where Hydra's override grammar would not read it as
    one value (spaces, letters outside ASCII, brackets): any directory name works as given."""
    key, sep, value = override.partition("=")
    if key.lstrip("+") != "hydra.run.dir" or not sep or re.fullmatch(r"[\w./~-]*", value, re.ASCII) \
            or value[:1] in "'\"":
        return override
    return f"{key}='" + value.replace("\\", "\\\\").replace("'", "\\'") + "'"


def _did_you_mean(key: str) -> str:
    """'; did you mean X?' for the run config's closest known key, or '' if none is close."""
    import difflib

    from airhockey_jax.running.rundir import flatten

    known = [k.split("[")[0] for k in flatten(to_dict(RunConfig()))]
    close = difflib.get_close_matches(key, sorted(set(known)), n=1, cutoff=0.8)
    return f"; did you mean {close[0]!r}?" if close else " (conf/config.yaml and airhockey_jax/config.py list the keys)"


def expand_variants(run: RunConfig) -> RunConfig:
    """The run with its conditions replaced by conditions x readout variants (variant-major), each
    named `<condition>@<variant>` with the variant's rule settings on the condition's, and
    `readout_variants` emptied: a saved config lists the expanded conditions."""
    if not run.readout_variants:
        return run
    names = [v.name for v in run.readout_variants]
    if len(set(names)) != len(names) or any(not n or "@" in n for n in names):
        raise ConfigError(f"readout_variants need unique, non-empty names without '@', got {names}")
    expanded = tuple(dataclasses.replace(c, name=f"{c.name}@{v.name}", readout=c.readout.merged(v.readout))
                     for v in run.readout_variants for c in run.conditions)
    return dataclasses.replace(run, conditions=expanded, readout_variants=())


def build_run_config(data: Dict[str, Any]) -> RunConfig:
    """The validated `RunConfig` of a resolved config tree (readout variants expanded, the
    machine's "auto" physics choices resolved): its schema (`RunConfig.validate`), its physics
    backend on this machine and each condition's puck start on the table, before anything is
    written or compiled."""
    data = dict(data)
    data.pop("hydra", None)
    if isinstance(data.get("conditions"), (list, tuple)):  # declared names -> their fields
        data["conditions"] = catalogue.expand(list(data["conditions"]))
    run = expand_variants(from_dict(RunConfig, data))
    run.validate()
    check_backend(run.env)
    for c in run.conditions:
        check_condition_start(run.env.table, c)
    if run.logger not in LOGGERS:
        raise ConfigError(f"logger must be one of {sorted(LOGGERS)}, got {run.logger!r}")
    if run.compilation_cache_dir:  # absolute, so a report run from elsewhere finds the run's cache
        cache = os.path.abspath(os.path.expanduser(run.compilation_cache_dir))
        if os.path.exists(cache) and not os.path.isdir(cache):
            raise ConfigError(f"compilation_cache_dir {run.compilation_cache_dir!r} is a file, not a directory")
        run = dataclasses.replace(run, compilation_cache_dir=cache)
    # the "auto" choices that change rounding made for this machine (the physics' forms, the
    # reservoir's input product), so the run's recorded config names them; the window's form
    # gives the same numbers either way and stays "auto"
    platform = jax.default_backend()
    reservoir = run.agent.reservoir
    reservoir = dataclasses.replace(reservoir, input_product=reservoir.resolve(platform).input_product)
    return dataclasses.replace(run, env=run.env.resolve(platform), agent=dataclasses.replace(run.agent, reservoir=reservoir))
