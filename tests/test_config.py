"""Configuration: bad values rejected before compiling, the YAML tree, experiments, the CLI."""

import dataclasses
import os
import subprocess
import sys
import tempfile

import jax
import kinematic  # noqa: F401  (registers env.mjx_impl=kinematic)
import pytest
import yaml

from airhockey_jax.config import AgentConfig, ConfigError, EncoderConfig, EnvConfig, ReservoirConfig, RunConfig, readout_of, to_dict
from airhockey_jax.running.experiment import build_run_config, compose

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@pytest.mark.parametrize(
    "patch, match",
    [
        ({"n_seeds": -1}, "n_seeds"),
        ({"n_episodes": 5}, "multiple"),
        ({"seed": 2**32 + 5}, r"seed must be in \[0, 2\*\*32\)"),  # a JAX key would alias it to seed 5
        ({"agent": {"readout": {"learning_rate": -1.0}}}, "^agent.readout.learning_rate must be positive"),
        ({"agent": {"reservoir": {"n_neuron": 10}}}, r"unknown config key\(s\) \['agent\.reservoir\.n_neuron'\]"),
        ({"agent": {"readout": {"learning_rate": float("inf")}}}, "agent.readout.learning_rate must be a finite"),
        ({"conditions": [{"name": "c", "heading_deg": float("nan")}]}, r"conditions\[0\]\.heading_deg must be a finite"),
        ({"conditions": [{"name": "c", "speed_max_mps": float("inf")}]}, "speed_max_mps must be a finite"),
        ({"compilation_cache_dir": __file__}, "is a file, not a directory"),
        ({"cpu_devices": 0}, "cpu_devices must be >= 1"),
        ({"xla_cpu_vector_width": 384}, r"xla_cpu_vector_width must be 0 \(auto\), 128, 256 or 512"),
        ({"xla_cpu_optimization_level": 4}, r"xla_cpu_optimization_level must be 0 \(XLA's own\), 1, 2 or 3"),
        ({"agent": {"readout": {"learning_rate": "fast"}}}, "learning_rate must be a number"),
        ({"agent": {"readout": {"optimizer": "rmsprop"}}}, "optimizer"),
        ({"conditions": [{"name": "bad", "speed_min_mps": 2.0, "speed_max_mps": 1.0}]}, "min > max"),
        ({"conditions": [{"name": "set", "speed_min_mps": 1.0, "speed_max_mps": 1.5, "speeds_mps": [0.9]}]},
         "condition 'set': speeds_mps \\[0.9\\] must lie in"),
        ({"conditions": [{"name": "off", "x_m": 2.6}]}, "outside the table"),
        ({"conditions": [{"name": "a/b"}]}, r"condition name 'a/b' must be letters"),
        ({"conditions": [{"name": ""}]}, r"condition name '' must be letters"),
        ({"conditions": [{"name": "x@y@z"}]}, r"condition name 'x@y@z' must be letters"),
        ({"conditions": [{"name": ".."}]}, r"not '\.' or '\.\.'"),
        ({"env": {"time_limit_s": -1.0}}, "time_limit_s"),
        ({"env": {"table": {"mjx_ls_iterations": 0}}}, "mjx_ls_iterations must be >= 1"),
        ({"env": {"table": {"cone": "conical"}}}, "cone must be 'elliptic' or 'pyramidal'"),
        ({"env": {"table": {"cone": "pyramidal"}}}, "pyramidal cone needs rim_friction <= 10"),
        ({"env": {"mjx_impl": "cuda"}}, "mjx_impl must be 'jax', 'warp', 'planar' or 'kinematic'"),
        ({"env": {"mjx_impl": "warp", "warp_max_lanes": 0}}, "warp_max_lanes must be >= 1"),
        ({"env": {"mjx_impl": "planar", "planar_kernel": "triton"}}, "planar_kernel must be"),
        ({"agent": {"readout": {"warmup_updates": -1}}}, "warmup_updates must be >= 0"),
        ({"agent": {"readout": {"lr_half_life_updates": -5.0}}}, "lr_half_life_updates must be >= 0"),
        ({"readout_variants": [{"name": "a"}, {"name": "a"}]}, "unique"),
        ({"readout_variants": [{"name": "x@y"}]}, "without '@'"),
        ({"readout_variants": [{"name": "v", "readout": {"mean_direction_damping": 1.5}}]},
         r"condition 'stationary@v': readout.mean_direction_damping must be in \[0, 1\)"),
        ({"readout_variants": [{"name": "v", "readout": {"learning_rat": 1.0}}]}, "unknown config key"),
        ({"conditions": [{"name": "c", "readout": {"warmup_updates": -3}}]}, "condition 'c': readout.warmup_updates"),
    ],
)
def test_bad_configs_rejected(patch, match):
    base = to_dict(RunConfig())

    def merge(d, p):
        for k, v in p.items():
            d[k] = merge(d[k], v) if isinstance(v, dict) and isinstance(d.get(k), dict) else v
        return d

    with pytest.raises(ConfigError, match=match):
        build_run_config(merge(base, patch))


def test_hydra_defaults_are_the_dataclasses():
    """conf/config.yaml holds Hydra's directives only; the composed defaults build RunConfig()
    itself (every type survives the round trip through Hydra's tree)."""
    with open(os.path.join(ROOT, "conf", "config.yaml")) as f:
        data = yaml.safe_load(f)
    assert set(data) == {"defaults", "hydra"}
    defaults = RunConfig()
    # the run records its machine's physics and input-product choices and the cache directory as
    # an absolute path
    platform = jax.default_backend()
    reservoir = dataclasses.replace(defaults.agent.reservoir,
                                    input_product=defaults.agent.reservoir.resolve(platform).input_product)
    assert build_run_config(compose([])[0]) == dataclasses.replace(
        defaults, env=defaults.env.resolve(platform), agent=dataclasses.replace(defaults.agent, reservoir=reservoir),
        compilation_cache_dir=os.path.abspath(defaults.compilation_cache_dir))


def test_reservoir_window_form_chosen_by_platform():
    auto = ReservoirConfig()
    assert (auto.resolve("cpu").window_form, auto.resolve("gpu").window_form) == ("fused", "fused")
    assert (auto.resolve("cpu").fused_kernel, auto.resolve("gpu").fused_kernel) == ("one_kernel", "xla")
    explicit = dataclasses.replace(auto, window_form="scan", fused_kernel="xla", input_product="weights")
    assert explicit.resolve("cpu") == explicit
    with pytest.raises(ConfigError, match="window_form"):
        dataclasses.replace(auto, window_form="loop").validate()
    with pytest.raises(ConfigError, match="fused_kernel"):
        dataclasses.replace(auto, fused_kernel="triton").validate()
    # the forms give the same numbers, so the recorded config keeps "auto" (runs recorded before
    # the option existed compare equal to it)
    recorded = build_run_config(to_dict(RunConfig())).agent.reservoir
    assert (recorded.window_form, recorded.fused_kernel) == ("auto", "auto")


def test_reservoir_input_product_chosen_by_platform_and_bounded():
    auto = ReservoirConfig()
    assert (auto.resolve("cpu").input_product, auto.resolve("gpu").input_product) == ("multiplicities", "weights")
    with pytest.raises(ConfigError, match="input_product"):
        dataclasses.replace(auto, input_product="sparse").validate()
    with pytest.raises(ConfigError, match="max_multiplicity"):
        dataclasses.replace(auto, max_multiplicity=200).validate()
    slow = AgentConfig(encoder=EncoderConfig(peak_rate_hz=1000.0), reservoir=dataclasses.replace(auto, dt_ms=200.0))
    # (up to 201 spikes a step)
    with pytest.raises(ConfigError, match="126 input spikes"):
        slow.validate()
    dataclasses.replace(slow, reservoir=dataclasses.replace(slow.reservoir, input_product="weights")).validate()


def test_default_physics_is_planar_its_kernel_chosen_by_platform():
    auto = EnvConfig()
    gpu, cpu = auto.resolve("gpu"), auto.resolve("cpu")
    assert (gpu.mjx_impl, gpu.planar_kernel) == ("planar", "control_step")
    assert (cpu.mjx_impl, cpu.planar_kernel) == ("planar", "xla_grouped")
    explicit = dataclasses.replace(auto, mjx_impl="jax", planar_kernel="substep")
    assert explicit.resolve("gpu") == explicit.resolve("cpu") == explicit
    with pytest.raises(ConfigError, match="fuse_static_bodies"):
        dataclasses.replace(auto, table=dataclasses.replace(auto.table, fuse_static_bodies=False)).validate()
    # the sweep's run config (and so its config.yaml) names the choice made for this machine
    assert build_run_config(to_dict(RunConfig())).env == auto.resolve(jax.default_backend())


def test_xla_cpu_options_reach_cpu_programs_only():
    """The sweep's XLA options: on the CPU options this XLA knows (an unknown name fails the
    compile), the vector width fixed or the host's, LLVM's level only where set; on a GPU none."""
    from airhockey_jax.running.runner import compiler_options, host_vector_width

    off = RunConfig(xla_cpu_vector_width=256)
    on = RunConfig(xla_cpu_fusion_emitters=True, xla_cpu_vector_width=512, xla_cpu_optimization_level=1)
    assert compiler_options(off, "cpu") == (("xla_cpu_use_fusion_emitters", False), ("xla_cpu_prefer_vector_width", 256))
    assert compiler_options(on, "cpu") == (("xla_cpu_use_fusion_emitters", True), ("xla_cpu_prefer_vector_width", 512),
                                           ("xla_backend_optimization_level", 1))
    auto = compiler_options(RunConfig(), "cpu")
    assert auto[1:] == ((("xla_cpu_prefer_vector_width", host_vector_width()),) if host_vector_width() else ())
    assert compiler_options(on, "gpu") == compiler_options(RunConfig(), "gpu") == ()
    for options in (off, on, RunConfig()):
        f = jax.jit(lambda x: 2.0 * x + 1.0, compiler_options=dict(compiler_options(options, "cpu")))
        assert float(f(1.0)) == 3.0


@pytest.mark.parametrize("name", ["smoke", "task_generalization", "encoding_range", "paper", "paper_damped",
                                  "paper_closest", "paper_start_0.45", "paper_readouts", "tuning_readouts",
                                  "cone_check", "sensor_study"])
def test_experiments_compose_and_validate(name):
    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf

    from airhockey_jax.running.experiment import store_defaults

    store_defaults()  # conf/config.yaml's first default, as the sweep's own compose stores it
    with initialize_config_dir(config_dir=os.path.join(ROOT, "conf"), version_base=None):
        cfg = compose(config_name="config", overrides=[f"+experiment={name}"])
    run = build_run_config(OmegaConf.to_container(cfg, resolve=False))
    assert run.name == name
    if name == "tuning_readouts":  # calibration: never the reported seeds (seed 0, fold-ins 0-9)
        assert run.seed != 0 and run.n_seeds == 16 and len(run.conditions) == 16
        assert {readout_of(run.agent.readout, c) for c in run.conditions if c.name.endswith("@eq1")} == {RunConfig().agent.readout}
    elif name == "cone_check":  # calibration on tuning seeds; the cone comes from the command line
        assert run.seed != 0 and run.env.table.cone == "elliptic" and len(run.conditions) == 2
    elif name != "smoke":
        assert run.n_seeds == 10 and run.n_episodes == 2000 and run.agent.reservoir.n_neurons == 1020
        assert len(run.conditions) == {"paper_readouts": 24, "sensor_study": 7}.get(name, 8 if name.startswith("paper") else 4)
        damped = name in ("paper_damped", "paper_closest")  # the experiments that depart from Eq. 1 for every lane
        assert run.agent.readout.mean_direction_damping == (0.98 if damped else 0.0)
        assert run.agent.readout.learning_rate == (5e-6 if damped else RunConfig().agent.readout.learning_rate)
    if name == "paper_closest":  # the closest departure: damped, warmed up, 0.45 s strokes
        assert run.agent.readout.warmup_updates == 10 and run.env.primitives.forward_duration_s == 0.45
    if name == "sensor_study":  # the observation model's values reach the conditions
        assert [c.sensor_delay_steps for c in run.conditions] == [0, 1, 2, 3, 0, 0, 0]
        assert run.train_config().sensor.max_delay_steps == 3 and run.train_config().sensor.noisy
    if name == "paper_readouts":  # Eq. 1, paper_damped's rule and it with a 10-update warm-up, side by side
        rules = {c.name.split("@")[1]: readout_of(run.agent.readout, c) for c in run.conditions}
        assert rules["eq1"] == RunConfig().agent.readout
        assert rules["damped"].mean_direction_damping == 0.98 and rules["damped"].learning_rate == 5e-6
        assert rules["damped_warmup10"] == dataclasses.replace(rules["damped"], warmup_updates=10)


def test_report_finds_an_experiments_conditions_declared_by_name():
    from airhockey_jax.analysis.report import experiment_conditions

    for name in ("encoding_range", "paper"):  # conditions named from conf/conditions.yaml
        assert experiment_conditions(name) == [c.name for c in build_run_config(compose([f"+experiment={name}"])[0]).conditions]
    assert experiment_conditions("encoding_range")[0] == "speed_0.7-0.9"


def test_a_typo_in_a_key_names_the_key_it_resembles():
    with pytest.raises(ConfigError, match=r"unknown config key 'n_episode'; did you mean 'n_episodes'\?"):
        compose(["+experiment=smoke", "n_episode=12"])
    with pytest.raises(ConfigError, match=r"unknown config key 'agent.readout.learnin_rate'; did you mean "
                                          r"'agent.readout.learning_rate'\?"):
        compose(["agent.readout.learnin_rate=1"])


@pytest.mark.parametrize("path", ["/tmp/a run", "/tmp/résultats", "/tmp/it's [1]"])
def test_any_directory_name_is_an_output_directory(path):
    assert compose(["+experiment=smoke", f"hydra.run.dir={path}"])[1] == path


def test_cli_rejects_unknown_experiment_and_bad_values():
    cmd = [sys.executable, "-m", "airhockey_jax.sweep"]
    bad = subprocess.run(cmd + ["+experiment=nope"], capture_output=True, text=True, cwd=ROOT)
    assert bad.returncode != 0 and "experiment" in bad.stderr and "nope" in bad.stderr
    never = os.path.join(tempfile.mkdtemp(), "never")
    neg = subprocess.run(cmd + ["n_seeds=-2", f"hydra.run.dir={never}"], capture_output=True, text=True, cwd=ROOT)
    assert neg.returncode == 2 and "n_seeds must be >= 1" in neg.stderr
    assert not os.path.exists(never)  # a rejected config creates nothing


def test_the_lane_rule_fields_are_one_list():
    """`ReadoutOverrides` and `readout.RuleParams` hold exactly `LANE_RULE_FIELDS`, each a
    `ReadoutConfig` field, the override's type that field's (optional)."""
    import typing

    from airhockey_jax.agent.readout import RuleParams, rule_params
    from airhockey_jax.config import LANE_RULE_FIELDS, ReadoutConfig, ReadoutOverrides

    assert [f.name for f in dataclasses.fields(ReadoutOverrides)] == list(LANE_RULE_FIELDS)
    assert [f.name for f in dataclasses.fields(RuleParams)] == list(LANE_RULE_FIELDS)
    hints, over = typing.get_type_hints(ReadoutConfig), typing.get_type_hints(ReadoutOverrides)
    assert all(over[n] == typing.Optional[hints[n]] for n in LANE_RULE_FIELDS)
    cfg = ReadoutConfig(learning_rate=0.5, warmup_updates=3)
    assert {n: float(v) for n, v in rule_params(cfg).items()} == {n: float(getattr(cfg, n)) for n in LANE_RULE_FIELDS}
