"""Conditions declared once (conf/conditions.yaml) and resolved by name into a run's config."""

import pytest

from airhockey_jax import catalogue
from airhockey_jax.config import ConfigError, RunConfig, to_dict
from airhockey_jax.running.experiment import build_run_config


def test_declared_names_and_like_resolve_to_the_declared_fields():
    data = to_dict(RunConfig())
    data["conditions"] = ["speed_0.7-0.9", {"like": "speed_0.7-0.9", "name": "probe", "y_m": 0.3},
                          {"name": "inline", "x_m": 1.1}]
    run = build_run_config(data)
    named, probe, inline = run.conditions
    assert (named.name, named.y_m, named.speed_min_mps, named.speed_max_mps, named.panel) == (
        "speed_0.7-0.9", -0.30, 0.7, 0.9, "encoding range")
    assert probe.name == "probe" and probe.y_m == 0.3 and probe.speed_max_mps == 0.9
    assert inline.name == "inline" and inline.x_m == 1.1 and inline.speed_max_mps == 0.0  # the dataclass defaults
    assert catalogue.paper_targets()["speed_0.7-0.9"] == (0.97, 150, "above 97 % within about 150 episodes")
    data["conditions"] = ["speed_9-10"]
    with pytest.raises(ConfigError, match=r"conditions\[0\]: unknown condition 'speed_9-10'"):
        build_run_config(data)
