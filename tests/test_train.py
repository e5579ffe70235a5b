"""The learning rule against brute force, the trainer's batching and resume, configs, NaN, learning."""

import dataclasses
import json
import os
import subprocess
import sys
import tempfile

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import yaml

import kinematic  # noqa: F401  (registers env.mjx_impl=kinematic, tiny_run's physics)
from airhockey_jax.agent import encoder as enc
from airhockey_jax.agent import readout as ro
from airhockey_jax.agent import reservoir as res
from airhockey_jax.config import (REFERENCE_PUCK_DAMPING_NSPM, AgentConfig, ConfigError, EnvConfig, ReadoutConfig,
                                  ReservoirConfig, TableConfig)
from airhockey_jax.experiment import (ConditionConfig, ReadoutOverrides, ReadoutVariant, RunConfig, build_run_config,
                                     conditions_pytree, readout_of, to_dict)
from airhockey_jax.env import AirHockeyEnv
from airhockey_jax.runner import PhysicsError, Runner
from airhockey_jax.sweep import execute
from airhockey_jax.train import make_train

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
LATERAL = ConditionConfig(name="lateral", x_m=1.0, y_m=0.3, speed_min_mps=1.0, speed_max_mps=1.5)


def tiny_run(**kw) -> RunConfig:
    base = dict(
        name="tiny", n_seeds=2, n_episodes=4, chunk_episodes=2, eval_episodes=1,
        conditions=(ConditionConfig(), LATERAL),
        # the trainer's plumbing holds for any deterministic physics: the physics-free stand-in of
        # kinematic.py and a rolled reservoir loop compile in a fraction of the real step's time;
        # the physics itself is checked in test_planar, test_table and test_env, and learns below
        env=EnvConfig(time_limit_s=0.6, mjx_impl="kinematic"),
        agent=AgentConfig(reservoir=ReservoirConfig(n_neurons=24, scan_unroll=1),
                          readout=ReadoutConfig(learning_rate=1e-3, init_std=0.1)),
    )
    base.update(kw)
    return RunConfig(**base)


def _with_baseline(run: RunConfig, rate: float = 0.5) -> RunConfig:
    readout = dataclasses.replace(run.agent.readout, baseline_rate=rate)
    return dataclasses.replace(run, agent=dataclasses.replace(run.agent, readout=readout))


@pytest.fixture(scope="module")
def tiny():
    run = tiny_run()
    fns = make_train(run.train_config())
    conds = conditions_pytree(run)
    return run, fns, conds


def _cond(conds, c):
    return jax.tree.map(lambda x: x[c], conds)


def test_eprop_gradient_matches_brute_force_eq1(tiny):
    run, fns, conds = tiny
    cond = _cond(conds, 1)
    state = fns.init(jax.random.key(5), cond)
    summ, (grad, e_sum, s_sum), traj = jax.jit(fns.episode)(state.weights, state.reservoir, cond, jax.random.key(9))
    traj = jax.device_get(traj)
    valid = traj["valid"]
    s, pi, a, r = (np.asarray(traj[k], np.float64) for k in ("filtered", "pi", "action", "reward"))
    gamma = run.agent.readout.gamma
    T, N = s.shape
    brute, brute_e = np.zeros((N, 2)), np.zeros((N, 2))
    for t in range(T):  # Eq. 1: sum_t r^t sum_{t' <= t} gamma^(t-t') (pi_k^t' - 1[a^t' = k]) s_i^t'
        if not valid[t]:
            continue
        brute_e += np.outer(s[t], pi[t] - np.eye(2)[int(a[t])])
        for tp in range(t + 1):
            if valid[tp]:
                onehot = np.eye(2)[int(a[tp])]
                brute += r[t] * gamma ** (t - tp) * np.outer(s[tp], pi[tp] - onehot)
    assert np.abs(brute).max() > 0
    np.testing.assert_allclose(np.asarray(grad), brute, rtol=1e-4, atol=1e-4 * np.abs(brute).max())
    np.testing.assert_allclose(np.asarray(e_sum), brute_e, rtol=1e-4, atol=1e-4 * np.abs(brute_e).max())
    np.testing.assert_allclose(np.asarray(s_sum), s[valid].sum(0), rtol=1e-5)
    assert int(summ["length"]) == valid.sum()
    np.testing.assert_allclose(float(summ["ret"]), r[valid].sum(), rtol=1e-5)
    # with a baseline b: sum_t' e^t' (R^t' - b), R^t' the discounted reward to go from t'
    b = 0.7
    brute_b = np.zeros((N, 2))
    for tp in range(T):
        if valid[tp]:
            togo = sum(r[t] * gamma ** (t - tp) for t in range(tp, T) if valid[t])
            brute_b += (togo - b) * np.outer(s[tp], pi[tp] - np.eye(2)[int(a[tp])])
    got = np.asarray(ro.with_baseline(grad, e_sum, b))
    np.testing.assert_allclose(got, brute_b, rtol=1e-4, atol=1e-4 * np.abs(brute_b).max())


def test_mean_direction_damping_is_a_projection():
    rng = np.random.default_rng(0)
    G, s_sum = rng.normal(size=(7, 2)), rng.uniform(1, 2, size=7)
    u = s_sum / np.linalg.norm(s_sum)
    P = np.eye(7) - 0.9 * np.outer(u, u)
    np.testing.assert_allclose(np.asarray(ro.damp_mean_direction(jnp.asarray(G), jnp.asarray(s_sum), 0.9)), P @ G,
                               rtol=1e-5, atol=1e-6)
    assert np.all(np.linalg.eigvalsh(P) > 0)  # an ascent direction still
    out = np.asarray(ro.damp_mean_direction(jnp.asarray(np.outer(u, [1.0, -1.0])), jnp.asarray(s_sum), 0.9))
    np.testing.assert_allclose(out, 0.1 * np.outer(u, [1.0, -1.0]), rtol=1e-5)  # along u: scaled by 1 - c


@pytest.mark.parametrize("baseline_rate, damping, warmup", [(0.0, 0.0, 0), (0.5, 0.0, 0), (0.5, 0.9, 0), (0.0, 0.9, 4)])
def test_update_is_sgd_on_the_two_trials(baseline_rate, damping, warmup):
    run = _with_baseline(tiny_run(), baseline_rate)
    readout = dataclasses.replace(run.agent.readout, mean_direction_damping=damping, warmup_updates=warmup)
    run = dataclasses.replace(run, agent=dataclasses.replace(run.agent, readout=readout))
    fns = make_train(run.train_config())
    cond = _cond(conditions_pytree(run), 1)
    s0 = fns.init(jax.random.key(5), cond)
    s0 = s0.replace(baseline=jnp.float32(-1.5))  # a baseline from earlier updates
    s1, m = jax.jit(lambda s, c: fns.run(s, c, 1))(s0, cond)  # the rule's values are arguments: one program
    _, k_ep = jax.random.split(s0.key)
    keys = jax.random.split(k_ep, 2)  # the update's two trials share the same weights
    g, s_tot, rets = 0.0, 0.0, []
    for k in keys:
        summ, (G, e_sum, s_sum), _ = jax.jit(fns.episode)(s0.weights, s0.reservoir, cond, k)
        g = g + np.asarray(G, np.float64) - (-1.5 if baseline_rate else 0.0) * np.asarray(e_sum, np.float64)
        s_tot = s_tot + np.asarray(s_sum, np.float64)
        rets.append(float(summ["ret"]))
    u = s_tot / np.linalg.norm(s_tot)
    g = g - damping * np.outer(u, u @ g)
    lr = run.agent.readout.learning_rate / (warmup if warmup else 1)  # the first update of a warm-up: 1 / warmup
    np.testing.assert_allclose(np.asarray(s1.weights), np.asarray(s0.weights) - lr * g, rtol=1e-5, atol=1e-7)
    np.testing.assert_allclose(float(s1.baseline), -1.5 + baseline_rate * (np.mean(rets) + 1.5), rtol=1e-5)


def test_warmup_ramps_the_step_linearly():
    """readout.warmup_updates = 4: updates 0..5 step by lr x 1/4, 2/4, 3/4, 1, 1, 1."""
    rule = ro.rule_params(dataclasses.replace(ReadoutConfig(), learning_rate=0.1, warmup_updates=4))
    steps = [float(ro.step_size(rule, jnp.int32(k))) for k in range(6)]
    np.testing.assert_allclose(steps, 0.1 * np.array([0.25, 0.5, 0.75, 1.0, 1.0, 1.0]), rtol=1e-6)
    plain = ro.rule_params(ReadoutConfig())  # warmup_updates = 0: Eq. 1's constant step from the first update
    assert [float(ro.step_size(plain, jnp.int32(k))) for k in (0, 7)] == [pytest.approx(ReadoutConfig().learning_rate)] * 2
    opt = ro.make_optimizer(ReadoutConfig())  # the direction at unit step: optax descends, -grad
    assert float(opt.update(jnp.ones(3), opt.init(jnp.zeros(3)), jnp.zeros(3))[0][0]) == -1.0


def test_readout_variants_are_lanes_equal_to_their_own_runs():
    """A run with readout variants gives each variant's lanes the results of a run with that
    variant's settings as the run's own agent.readout (the rule is per lane, not per program)."""
    alt = ReadoutOverrides(learning_rate=3e-3, mean_direction_damping=0.9, warmup_updates=2, baseline_rate=0.5)
    both = tiny_run(conditions=(LATERAL,), readout_variants=(ReadoutVariant("base"), ReadoutVariant("alt", alt)))
    assert [c.name for c in both.conditions] == ["lateral@base", "lateral@alt"]
    readout = dataclasses.replace(both.agent.readout, **{k: v for k, v in dataclasses.asdict(alt).items()})
    alone = tiny_run(conditions=(LATERAL,), agent=dataclasses.replace(both.agent, readout=readout))

    def go(run):
        r = Runner(run)
        st, m = r.run_chunk(r.init(r.keys, r.conditions), r.conditions)
        return r.grid({"weights": st.weights, "baseline": st.baseline}), r.grid(m)

    (sb, mb), (sa, ma) = go(both), go(alone)
    for k in ("success", "length"):
        np.testing.assert_array_equal(mb[k][1], ma[k][0], err_msg=k)
    np.testing.assert_allclose(mb["ret"][1], ma["ret"][0], rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(sb["weights"][1], sa["weights"][0], rtol=1e-5, atol=1e-7)
    np.testing.assert_allclose(sb["baseline"][1], sa["baseline"][0], rtol=1e-5, atol=1e-6)
    assert np.abs(sb["weights"][1] - sb["weights"][0]).max() > 1e-4  # the variants do differ
    np.testing.assert_array_equal(sb["baseline"][0], 0.0)  # and the base variant has no baseline


def test_auto_reset_gives_the_fixed_schedule_results():
    """Streaming updates (a seed's next pair starts when its trials end) vs one scan per update."""
    # pucks launched past the success line at random speeds: trials end at different steps
    away = ConditionConfig(name="away", x_m=1.0, y_m=0.0, speed_min_mps=0.8, speed_max_mps=2.0, heading_deg=0.0)
    run = _with_baseline(tiny_run(conditions=(away,)))
    fns, fixed = make_train(run.train_config()), make_train(dataclasses.replace(run.train_config(), auto_reset=False))
    assert run.train_config().auto_reset
    cond = _cond(conditions_pytree(run), 0)
    s0 = jax.vmap(fns.init, (0, None))(jax.random.split(jax.random.key(3), 2), cond)
    go = lambda f: jax.jit(jax.vmap(lambda s: f.run(s, cond, 3)))(s0)
    (sa, ma), (sb, mb) = go(fns), go(fixed)
    lengths = np.asarray(mb["length"])
    assert lengths.min() < run.env.max_steps, "some trial must end before the time limit"
    assert (lengths[..., 0] != lengths[..., 1]).any(), "trials of a pair must differ in length"
    for k in ("success", "length", "nan_step"):
        np.testing.assert_array_equal(np.asarray(ma[k]), np.asarray(mb[k]), err_msg=k)
    np.testing.assert_allclose(np.asarray(ma["ret"]), np.asarray(mb["ret"]), rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(np.asarray(sa.weights), np.asarray(sb.weights), rtol=1e-5, atol=1e-7)
    np.testing.assert_allclose(np.asarray(sa.baseline), np.asarray(sb.baseline), rtol=1e-5, atol=1e-6)
    np.testing.assert_array_equal(np.asarray(sa.updates_done), [3, 3])


def test_vmapped_trainer_equals_separate_runs(tiny):
    run, fns, conds = tiny
    cond = _cond(conds, 1)
    keys = jax.random.split(jax.random.key(0), 2)
    train = jax.jit(fns.train)
    st_b, m_b = jax.jit(jax.vmap(fns.train, (0, None)))(keys, cond)
    for i in range(2):
        st, m = train(keys[i], cond)
        for k in ("success", "length"):
            np.testing.assert_array_equal(np.asarray(m[k]), np.asarray(m_b[k][i]))
        np.testing.assert_allclose(np.asarray(m["ret"]), np.asarray(m_b["ret"][i]), rtol=1e-5, atol=1e-5)
        np.testing.assert_allclose(np.asarray(st.weights), np.asarray(st_b.weights[i]), rtol=1e-5, atol=1e-6)


BACKEND_COMPILE = "/jax/core/compile/backend_compile_duration"  # JAX's monitoring event of an XLA compile


class _Interrupt(Exception):
    pass


def test_resume_after_interruption_equals_uninterrupted(tmp_path):
    run = _with_baseline(tiny_run())  # the baseline is learned state: it must be checkpointed too
    runner = Runner(run)  # compiled once, shared by the three executions
    # the sweep's programs that XLA compiles, by name: the first execution compiles all three,
    # the second and third reuse them (the restored state has the fresh state's types and layout)
    compiled = []  # (program name, compile seconds)
    programs = lambda: sorted(p for p in ("init_lane", "train_chunk", "evaluate_keyed")
                              if any(p in f for f, _ in compiled))
    listener = lambda event, secs, fun_name="", **kw: compiled.append((fun_name, secs)) if event == BACKEND_COMPILE else None
    jax.monitoring.register_event_duration_secs_listener(listener)
    try:
        a = tmp_path / "a"
        summary_a = execute(run, str(a), log=lambda s: None, runner=runner)
        assert programs() == ["evaluate_keyed", "init_lane", "train_chunk"]
        # the startup time it reports covers the compiles, which all finish before the first chunk
        assert max(secs for _, secs in compiled) <= summary_a["startup_s"] <= summary_a["wall_s"]
        assert json.loads((a / "summary.json").read_text())["startup_s"] == summary_a["startup_s"]
        compiled.clear()

        b = tmp_path / "b"

        def interrupt(msg):
            if msg.startswith("["):  # the progress line printed after the first chunk's checkpoint
                raise _Interrupt

        with pytest.raises(_Interrupt):
            execute(run, str(b), log=interrupt, runner=runner)
        assert not (b / "episodes.csv").exists()
        logs = []
        summary_b = execute(run, str(b), log=logs.append, runner=runner)
    finally:
        jax.monitoring.unregister_event_duration_listener(listener)
    assert any("resumed" in line for line in logs)
    assert programs() == []
    assert (a / "episodes.csv").read_text() == (b / "episodes.csv").read_text()
    assert summary_a["conditions"] == summary_b["conditions"]
    # the results table is complete and tidy
    rows = (a / "episodes.csv").read_text().strip().splitlines()
    assert rows[0] == "condition,seed,episode,success,return,length"
    assert len(rows) == 1 + 2 * 2 * 4
    # a different configuration in the same directory is refused, not mixed, and leaves the
    # finished run's files as they were
    config_b = (b / "config.yaml").read_text()
    with pytest.raises(ConfigError, match="different configuration"):
        execute(dataclasses.replace(run, seed=1), str(b), log=lambda s: None)
    assert (b / "config.yaml").read_text() == config_b


def test_runs_differing_only_in_values_share_their_programs():
    """JAX's persistent compilation cache (`compilation_cache_dir`) keys on the lowered program:
    two runs that differ in seed and in condition and readout values must lower the sweep's
    programs (init, training chunk, evaluation) to the same text, so the second loads them."""
    def lowered(run):
        r = Runner(run)
        state = r.init(r.keys, r.conditions)
        return [r.init.lower(r.keys, r.conditions).as_text(), r.run_chunk.lower(state, r.conditions).as_text(),
                r.evaluate_keyed.lower(state, r.conditions, r.eval_key).as_text()]

    other = (ConditionConfig(name="other", x_m=0.9, y_m=0.2, speed_min_mps=0.5, speed_max_mps=0.8,
                             readout=ReadoutOverrides(learning_rate=3e-4)), LATERAL)
    a, b = lowered(tiny_run()), lowered(tiny_run(seed=7, conditions=other))
    assert [x == y for x, y in zip(a, b)] == [True, True, True]


def test_report_of_a_subset_reproduces_the_runs_own_results(tmp_path):
    """The per-experiment report restores the last checkpoint and picks its conditions' lanes:
    its statistics and per-episode rows are the run's own for those conditions."""
    import gzip

    from airhockey_jax.report import report

    damped = ReadoutVariant("damped", ReadoutOverrides(mean_direction_damping=0.5))
    run = tiny_run(readout_variants=(ReadoutVariant("eq1"), damped))
    summary = execute(run, str(tmp_path / "run"), log=lambda s: None)
    out = tmp_path / "rep"
    sub = report(str(tmp_path / "run"), ["lateral"], str(out), "sub", profile_episodes=2, log=lambda s: None,
                 variant="damped")
    assert list(sub["conditions"]) == ["lateral"]  # reported under the plain name
    assert sub["conditions"]["lateral"] == summary["conditions"]["lateral@damped"]
    assert sub["evaluation"]["lateral"] == summary["evaluation"]["lateral@damped"]
    assert sub["readout"]["lateral"]["mean_direction_damping"] == 0.5
    rows = (tmp_path / "run" / "episodes.csv").read_text().strip().splitlines()
    mine = gzip.open(out / "episodes.csv.gz", "rt").read().strip().splitlines()
    assert mine == [rows[0]] + [r.replace("lateral@damped,", "lateral,") for r in rows[1:]
                                if r.startswith("lateral@damped,")]
    prof = json.loads((out / "speed_profile.json").read_text())
    assert prof[0]["condition"] == "lateral" and sum(b["episodes"] for b in prof[0]["bins"]) == 2 * run.n_seeds
    with pytest.raises(ConfigError, match="no condition"):
        report(str(tmp_path / "run"), ["nope"], str(out), "sub", log=lambda s: None)
    with pytest.raises(ConfigError, match="no condition"):
        report(str(tmp_path / "run"), ["lateral"], str(out), "sub", log=lambda s: None, variant="nope")


def test_nan_blow_up_is_reported_and_not_written(tmp_path):
    # a 1e-12 kg puck with the reference damping is explicitly unstable at 1 ms: it must blow up
    run = tiny_run(env=EnvConfig(time_limit_s=0.6, table=TableConfig(puck_mass_kg=1e-12, puck_damping_Nspm=REFERENCE_PUCK_DAMPING_NSPM)),
                   conditions=(LATERAL,))
    with pytest.raises(PhysicsError, match=r"condition 'lateral', seed \d+, episode \d+, control step \d+"):
        execute(run, str(tmp_path), log=lambda s: None)
    assert not (tmp_path / "episodes.csv").exists() and not (tmp_path / "summary.json").exists()


@pytest.mark.parametrize(
    "patch, match",
    [
        ({"n_seeds": -1}, "n_seeds"),
        ({"n_episodes": 5}, "multiple"),
        ({"agent": {"reservoir": {"n_neuron": 10}}}, r"unknown config key\(s\) \['agent\.reservoir\.n_neuron'\]"),
        ({"agent": {"readout": {"learning_rate": float("inf")}}}, "agent.readout.learning_rate must be a finite"),
        ({"conditions": [{"name": "c", "heading_deg": float("nan")}]}, r"conditions\[0\]\.heading_deg must be a finite"),
        ({"conditions": [{"name": "c", "speed_max_mps": float("inf")}]}, "speed_max_mps must be a finite"),
        ({"compilation_cache_dir": __file__}, "is a file, not a directory"),
        ({"agent": {"readout": {"learning_rate": "fast"}}}, "learning_rate must be a number"),
        ({"agent": {"readout": {"optimizer": "rmsprop"}}}, "optimizer"),
        ({"conditions": [{"name": "bad", "speed_min_mps": 2.0, "speed_max_mps": 1.0}]}, "min > max"),
        ({"conditions": [{"name": "off", "x_m": 2.6}]}, "outside the table"),
        ({"env": {"time_limit_s": -1.0}}, "time_limit_s"),
        ({"env": {"table": {"mjx_ls_iterations": 0}}}, "mjx_ls_iterations must be >= 1"),
        ({"env": {"table": {"cone": "conical"}}}, "cone must be 'elliptic' or 'pyramidal'"),
        ({"env": {"table": {"cone": "pyramidal"}}}, "pyramidal cone needs rim_friction <= 10"),
        ({"env": {"mjx_impl": "cuda"}}, "mjx_impl must be 'auto', 'jax', 'warp', 'planar' or 'kinematic'"),
        ({"env": {"mjx_impl": "warp", "warp_max_lanes": 0}}, "warp_max_lanes must be >= 1"),
        ({"env": {"mjx_impl": "planar", "planar_kernel": "triton"}}, "planar_kernel must be"),
        ({"agent": {"readout": {"warmup_updates": -1}}}, "warmup_updates must be >= 0"),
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


def test_config_yaml_mirrors_the_dataclasses():
    with open(os.path.join(ROOT, "conf", "config.yaml")) as f:
        data = yaml.safe_load(f)
    data.pop("defaults")  # Hydra's directives, not part of the run's configuration
    defaults = RunConfig()
    assert data["env"]["mjx_impl"] == defaults.env.mjx_impl == "auto"
    # the run records its machine's physics choice and the cache directory as an absolute path
    assert to_dict(build_run_config(data)) == to_dict(dataclasses.replace(defaults, env=defaults.env.resolve(
        jax.default_backend()), compilation_cache_dir=os.path.abspath(defaults.compilation_cache_dir)))


def test_auto_physics_is_planar_on_a_gpu_and_mjx_elsewhere():
    auto = EnvConfig()
    gpu, cpu = auto.resolve("gpu"), auto.resolve("cpu")
    assert (gpu.mjx_impl, gpu.planar_kernel) == ("planar", "control_step")
    assert (cpu.mjx_impl, cpu.planar_kernel) == ("jax", "xla")
    explicit = dataclasses.replace(auto, mjx_impl="planar", planar_kernel="substep")
    assert explicit.resolve("gpu") == explicit.resolve("cpu") == explicit
    # the sweep's run config (and so its config.yaml) names the choice made for this machine
    assert build_run_config(to_dict(RunConfig())).env == auto.resolve(jax.default_backend())


@pytest.mark.parametrize("name", ["smoke", "task_generalization", "encoding_range", "paper", "paper_damped",
                                  "paper_readouts", "tuning_readouts", "cone_check"])
def test_experiments_compose_and_validate(name):
    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf

    with initialize_config_dir(config_dir=os.path.join(ROOT, "conf"), version_base=None):
        cfg = compose(config_name="config", overrides=[f"+experiment={name}"])
    run = build_run_config(OmegaConf.to_container(cfg, resolve=False))
    assert run.name == name
    if name == "tuning_readouts":  # calibration: never the reported seeds (seed 0, fold-ins 0-9)
        assert run.seed != 0 and run.n_seeds == 16 and len(run.conditions) == 16
        assert {readout_of(run, c) for c in run.conditions if c.name.endswith("@eq1")} == {RunConfig().agent.readout}
    elif name == "cone_check":  # calibration on tuning seeds; the cone comes from the command line
        assert run.seed != 0 and run.env.table.cone == "elliptic" and len(run.conditions) == 2
    elif name != "smoke":
        assert run.n_seeds == 10 and run.n_episodes == 2000 and run.agent.reservoir.n_neurons == 1020
        assert len(run.conditions) == {"paper_readouts": 24}.get(name, 8 if name.startswith("paper") else 4)
        damped = name == "paper_damped"  # the one experiment that departs from Eq. 1 for every lane
        assert run.agent.readout.mean_direction_damping == (0.98 if damped else 0.0)
        assert run.agent.readout.learning_rate == (5e-6 if damped else RunConfig().agent.readout.learning_rate)
    if name == "paper_readouts":  # Eq. 1, paper_damped's rule and it with a 10-update warm-up, side by side
        rules = {c.name.split("@")[1]: readout_of(run, c) for c in run.conditions}
        assert rules["eq1"] == RunConfig().agent.readout
        assert rules["damped"].mean_direction_damping == 0.98 and rules["damped"].learning_rate == 5e-6
        assert rules["damped_warmup10"] == dataclasses.replace(rules["damped"], warmup_updates=10)


def test_cli_rejects_unknown_experiment_and_bad_values():
    cmd = [sys.executable, "-m", "airhockey_jax.sweep"]
    bad = subprocess.run(cmd + ["+experiment=nope"], capture_output=True, text=True, cwd=ROOT)
    assert bad.returncode != 0 and "experiment" in bad.stderr and "nope" in bad.stderr
    never = os.path.join(tempfile.mkdtemp(), "never")
    neg = subprocess.run(cmd + ["n_seeds=-2", f"hydra.run.dir={never}"], capture_output=True, text=True, cwd=ROOT)
    assert neg.returncode == 2 and "n_seeds must be >= 1" in neg.stderr
    assert not os.path.exists(never)  # a rejected config creates nothing


def test_learning_improves_on_the_stationary_puck():
    """From a uniform policy (zero readout) to a clearly better one on the paper's first task."""
    run = RunConfig(
        # the reference's puck damping (the default), named: on the frictionless table the
        # untrained agent already succeeds on most stationary episodes
        n_seeds=3, n_episodes=120, conditions=(ConditionConfig(),),
        env=EnvConfig(mjx_impl="planar", planar_kernel="xla", table=TableConfig(puck_damping_Nspm=REFERENCE_PUCK_DAMPING_NSPM)),
        agent=AgentConfig(reservoir=ReservoirConfig(n_neurons=128, scan_unroll=1),  # rolled loop: a faster compile
                          readout=ReadoutConfig(learning_rate=2e-6, init_std=0.0)),
    )
    fns = make_train(run.train_config())
    cond = _cond(conditions_pytree(run), 0)
    keys = jax.random.split(jax.random.key(42), run.n_seeds)
    init = jax.vmap(fns.init, (0, None))(keys, cond)
    final, metrics = jax.jit(jax.vmap(fns.train, (0, None)))(keys, cond)

    def evaluate(state):
        eval_keys = jax.random.split(jax.random.key(7), 16)
        ep = lambda st: jax.vmap(fns.episode, (None, None, None, 0))(st.weights, st.reservoir, cond, eval_keys)[0]
        return jax.device_get(jax.jit(jax.vmap(ep))(state))

    before, after = evaluate(init), evaluate(final)
    assert after["success"].mean() >= 0.9
    assert after["success"].mean() >= before["success"].mean() + 0.25
    assert after["length"].mean() <= 0.8 * before["length"].mean()
    online = np.asarray(metrics["success"]).reshape(run.n_seeds, -1)
    assert online[:, -20:].mean() > online[:, :20].mean()


def test_preroll_runs_the_reservoir_on_the_first_observation_before_the_first_action(tiny):
    """`reservoir.preroll_windows = k`: the step-0 filtered counts are those after k + 1 windows
    of the first observation, from rest (k = 0: the first window alone)."""
    run, _, conds = tiny
    cond = _cond(conds, 1)
    reservoir_cfg = dataclasses.replace(run.agent.reservoir, preroll_windows=2)
    fns = make_train(dataclasses.replace(run.train_config(), agent=dataclasses.replace(run.agent, reservoir=reservoir_cfg)))
    state = fns.init(jax.random.key(5), cond)
    _, _, traj = jax.jit(fns.episode)(state.weights, state.reservoir, cond, jax.random.key(9))
    obs0, _ = AirHockeyEnv(run.env).reset(jax.random.split(jax.random.key(9))[0], cond.task)  # as `episode` resets
    spikes = enc.encode(obs0, cond.encoder, run.agent.encoder, 20, 1e-3)
    neurons, s = res.init_state(reservoir_cfg), jnp.zeros(reservoir_cfg.n_neurons)
    for _ in range(3):
        neurons, counts = res.run_window(neurons, spikes, state.reservoir, reservoir_cfg)
        s = ro.filter_counts(s, counts, run.agent.readout)
    assert float(s.sum()) > 0
    np.testing.assert_allclose(np.asarray(traj["filtered"][0]), np.asarray(s), rtol=1e-6)
