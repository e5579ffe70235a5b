"""The config tree on disk: where it is, its experiments, and the conditions declared once in
`conf/conditions.yaml` with the paper's figure beside each (docs/facts.md §4). Reads YAML only:
no JAX, no physics."""

from __future__ import annotations

import functools
import os
from typing import Any, Dict, List, Optional, Tuple

import yaml

from airhockey_jax.config import ConfigError


def conf_dir() -> str:
    """The Hydra config tree: `conf/` of the source tree, or the copy an installed wheel ships
    inside the package (pyproject.toml maps `conf/` to `airhockey_jax/conf`)."""
    here = os.path.dirname(os.path.abspath(__file__))  # the package
    for path in (os.path.join(here, "conf"), os.path.join(os.path.dirname(here), "conf")):
        if os.path.isfile(os.path.join(path, "config.yaml")):
            return path
    raise ConfigError(f"no config tree (conf/config.yaml) next to {here}; reinstall the package")


def experiments() -> list:
    """Names of the experiments in conf/experiment/."""
    return sorted(f[:-5] for f in os.listdir(os.path.join(conf_dir(), "experiment")) if f.endswith(".yaml"))


@functools.lru_cache(maxsize=1)
def _declared() -> Dict[str, Dict[str, Any]]:
    with open(os.path.join(conf_dir(), "conditions.yaml")) as f:
        return yaml.safe_load(f)


def conditions() -> Dict[str, Dict[str, Any]]:
    """Declared condition name -> its fields (as `config.ConditionConfig` takes them)."""
    return {name: dict(entry["condition"]) for name, entry in _declared().items()}


def paper_targets() -> Dict[str, Tuple[float, Optional[int], str]]:
    """Declared condition name -> the paper's (success level, episodes by which it is reached or
    None for an asymptote, the paper's words)."""
    return {name: (float(e["paper"]["success"]), e["paper"]["episodes"], e["paper"]["text"])
            for name, e in _declared().items() if "paper" in e}


def expand(items: List[Any]) -> List[Dict[str, Any]]:
    """An experiment's `conditions` list with declared names resolved: "NAME" is the declared
    condition, `{like: NAME, ...}` the declared one with the given fields replaced, any other
    mapping a condition declared in place."""
    declared, out = conditions(), []
    for i, item in enumerate(items):
        base, fields = (item, {}) if isinstance(item, str) else (None, item)
        if isinstance(item, dict) and "like" in item:
            base, fields = item["like"], {k: v for k, v in item.items() if k != "like"}
        if base is None:
            out.append(item)
            continue
        if base not in declared:
            raise ConfigError(f"conditions[{i}]: unknown condition {base!r}; declared in conf/conditions.yaml: "
                              f"{sorted(declared)}")
        out.append({"name": base, **declared[base], **fields})
    return out
