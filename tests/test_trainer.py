"""The trainer's batching: lanes against separate runs, the two schedules, resume, reports, NaN."""

import dataclasses
import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from tiny import BACKEND_COMPILE, LATERAL, _cond, _with_baseline, tiny_run

from airhockey_jax.agent import encoder as enc
from airhockey_jax.agent import readout as ro
from airhockey_jax.agent import reservoir as res
from airhockey_jax.config import (
    N_OBS,
    REFERENCE_PUCK_DAMPING_NSPM,
    ConditionConfig,
    ConfigError,
    EnvConfig,
    ReadoutOverrides,
    ReadoutVariant,
    TableConfig,
)
from airhockey_jax.running.runner import PhysicsError, Runner, lane_axis, seed_keys
from airhockey_jax.sweep import execute
from airhockey_jax.task.env import AirHockeyEnv
from airhockey_jax.train import conditions_pytree, make_train


def test_readout_variants_are_lanes_equal_to_their_own_runs():
    """A run with readout variants gives each variant's lanes the results of a run with that
    variant's settings as the run's own agent.readout (the rule is per lane, not per program)."""
    alt = ReadoutOverrides(learning_rate=3e-3, mean_direction_damping=0.9, warmup_updates=2, baseline_rate=0.5,
                           lr_half_life_updates=1.0)  # every lane rule field set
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
    # the sweep's form, one loop over both lanes (`chunk_lanes`): the lane that finishes first
    # steps on, and none of its results move
    steps = lengths.max(-1).sum(-1)  # a lane's control steps: its pairs' longer trials
    assert steps[0] != steps[1], "the lanes must finish at different steps"
    conds = jax.tree.map(lambda x: jnp.stack([x, x]), cond)
    sc, mc, _ = jax.jit(lambda s, c: fns.chunk_lanes(s, c, 3, 0, None, False))(s0, conds)
    for k in ma:
        np.testing.assert_array_equal(np.asarray(mc[k]), np.asarray(ma[k]), err_msg=k)
    np.testing.assert_array_equal(np.asarray(sc.updates_done), np.asarray(sa.updates_done))
    for k in ("weights", "baseline"):  # equal to float rounding: XLA compiles the two forms' sums alike or not
        np.testing.assert_allclose(np.asarray(getattr(sc, k)), np.asarray(getattr(sa, k)), rtol=1e-6, atol=1e-7, err_msg=k)


def test_the_chunk_forms_the_input_weights_once_outside_its_step_loop():
    """Under the weights' product the per-synapse matrix w_ij = m_ij w_i (`reservoir.formed`) is
    computed once a chunk, before the loop over control steps, not in every window: the
    chunk's jaxpr holds that product outside its while loop and none inside it."""
    run = tiny_run()
    reservoir = dataclasses.replace(run.agent.reservoir, input_product="weights")
    run = dataclasses.replace(run, agent=dataclasses.replace(run.agent, reservoir=reservoir))
    fns, cond = make_train(run.train_config()), _cond(conditions_pytree(run), 0)
    s0 = jax.eval_shape(jax.vmap(fns.init, (0, None)), jax.random.split(jax.random.key(0), 2), cond)
    jaxpr = jax.make_jaxpr(jax.vmap(lambda s: fns.chunk(s, cond, 1, 1, jax.random.key(1), False)))(s0).jaxpr
    shape = (reservoir.n_neurons, N_OBS * run.agent.encoder.n_per_variable)

    def products(j, inside=False):  # (inside a while loop?) of every (N, n_inputs) float product
        found = []
        for e in j.eqns:
            if e.primitive.name == "mul" and tuple(e.outvars[0].aval.shape[-2:]) == shape:
                found.append(inside)
            for sub in jax.tree.leaves(e.params, is_leaf=lambda x: hasattr(x, "eqns") or hasattr(x, "jaxpr")):
                if hasattr(sub, "eqns") or hasattr(sub, "jaxpr"):
                    found += products(getattr(sub, "jaxpr", sub), inside or e.primitive.name == "while")
        return found

    assert products(jaxpr) == [False]


@pytest.mark.parametrize("auto_reset", [True, False])
def test_the_chunks_evaluation_plays_the_episodes_of_episode(auto_reset):
    """The sweep's one program in its evaluation mode: an odd number of episodes of trials that
    end at different steps, with trained weights, gives `episode`'s summaries and valid steps
    (through `evaluate_agents`) and leaves the state as it was, so training goes on as without it."""
    away = ConditionConfig(name="away", x_m=1.0, y_m=0.0, speed_min_mps=0.8, speed_max_mps=2.0, heading_deg=0.0)
    run = dataclasses.replace(tiny_run(conditions=(away, LATERAL), eval_episodes=3), auto_reset=auto_reset)
    r = Runner(run)
    trained, _ = r.run_chunk(r.init(r.keys, r.conditions), r.conditions)
    kept = jax.tree.map(jnp.copy, trained)  # the evaluation donates its state
    state, (summ, steps) = r.evaluate(trained)
    ref, ref_steps = r.evaluate_agents(state.weights, state.reservoir, r.conditions, r.eval_key)
    data = lambda x: jax.random.key_data(x) if jnp.issubdtype(x.dtype, jax.dtypes.prng_key) else x
    assert jax.tree.all(jax.tree.map(lambda a, b: np.array_equal(data(a), data(b)), kept, state))
    lengths = np.asarray(ref["length"])
    assert lengths.shape == (4, 3) and (lengths != lengths[:, :1]).any(), "episodes must end at different steps"
    for k in ("success", "length", "nan_step"):
        np.testing.assert_array_equal(np.asarray(summ[k]), np.asarray(ref[k]), err_msg=k)
    for k in ("ret", "p_forward_sum"):
        np.testing.assert_allclose(np.asarray(summ[k]), np.asarray(ref[k]), rtol=1e-5, atol=1e-5, err_msg=k)
    valid = np.asarray(ref_steps["valid"])
    np.testing.assert_array_equal(np.asarray(steps["valid"]), valid)
    for k in ("action", "success"):
        np.testing.assert_array_equal(np.asarray(steps[k])[valid], np.asarray(ref_steps[k])[valid], err_msg=k)
    for k in ("p_forward", "distance_m"):
        np.testing.assert_allclose(np.asarray(steps[k])[valid], np.asarray(ref_steps[k])[valid], atol=1e-6, err_msg=k)
    # the next chunk from the evaluated state is the one from the state before it
    after, m = r.run_chunk(state, r.conditions)
    again, m2 = r.run_chunk(kept, r.conditions)
    np.testing.assert_array_equal(np.asarray(after.weights), np.asarray(again.weights))
    assert all(np.array_equal(np.asarray(m[k]), np.asarray(m2[k])) for k in m)


def test_lane_axis_is_conditions_by_seeds():
    """Lane c * n_seeds + s holds condition c and seed s's key (`lane_axis`: the runner's and the
    MLP baseline's lanes)."""
    run = tiny_run(n_seeds=3)
    conds = conditions_pytree(run)
    keys, lanes = lane_axis(run, conds)
    seeds = np.asarray(jax.random.key_data(seed_keys(run)))
    assert keys.shape[0] == 6 and not np.array_equal(seeds[0], seeds[1])
    for c in range(2):
        for s in range(3):
            np.testing.assert_array_equal(np.asarray(keys[c * 3 + s]), seeds[s])
            for lane, cond in zip(jax.tree.leaves(lanes), jax.tree.leaves(conds)):
                np.testing.assert_array_equal(np.asarray(lane[c * 3 + s]), np.asarray(cond[c]))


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


class _Interrupt(Exception):
    pass


def test_resume_after_interruption_equals_uninterrupted(tmp_path):
    run = _with_baseline(tiny_run())  # the baseline is learned state: it must be checkpointed too
    runner = Runner(run)  # compiled once, shared by the three executions
    # the sweep's programs that XLA compiles, by name (no evaluation program of its own): the first
    # execution compiles both, the second and third reuse them (the restored state has the fresh
    # state's types and layout)
    compiled = []  # (program name, compile seconds)
    programs = lambda: sorted(p for p in ("init_lane", "train_chunk", "evaluate")
                              if any(p in f for f, _ in compiled))
    listener = lambda event, secs, fun_name="", **kw: compiled.append((fun_name, secs)) if event == BACKEND_COMPILE else None
    jax.monitoring.register_event_duration_secs_listener(listener)
    try:
        a = tmp_path / "a"
        summary_a = execute(run, str(a), log=lambda s: None, runner=runner)
        assert programs() == ["init_lane", "train_chunk"]  # the evaluation is a mode of the chunk's program
        # once each: the chunk compiled from the state's shapes is the program its first call runs
        assert all(sum(p in f for f, _ in compiled) == 1 for p in programs())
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
    programs (init; the chunk that trains and evaluates) to the same text, so the second loads them."""
    def lowered(run):
        r = Runner(run)
        state = r.init(r.keys, r.conditions)
        return [r.init.lower(r.keys, r.conditions).as_text(),
                r.chunk.lower(state, r.conditions, r.eval_key, r.training).as_text()]

    other = (ConditionConfig(name="other", x_m=0.9, y_m=0.2, speed_min_mps=0.5, speed_max_mps=0.8,
                             readout=ReadoutOverrides(learning_rate=3e-4)), LATERAL)
    a, b = lowered(tiny_run()), lowered(tiny_run(seed=7, conditions=other))
    assert [x == y for x, y in zip(a, b)] == [True, True]


def test_report_of_a_subset_reproduces_the_runs_own_results(tmp_path):
    """The per-experiment report restores the last checkpoint and picks its conditions' lanes:
    its statistics and per-episode rows are the run's own for those conditions."""
    import gzip

    from airhockey_jax.analysis.report import report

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
    # (in MJX as in the stand-in physics, whose puck damping is explicit too)
    run = tiny_run(env=EnvConfig(time_limit_s=0.6, mjx_impl="kinematic",
                                 table=TableConfig(puck_mass_kg=1e-12, puck_damping_Nspm=REFERENCE_PUCK_DAMPING_NSPM)),
                   conditions=(LATERAL,))
    with pytest.raises(PhysicsError, match=r"condition 'lateral', seed \d+, episode \d+, control step \d+"):
        execute(run, str(tmp_path), log=lambda s: None)
    assert not (tmp_path / "episodes.csv").exists() and not (tmp_path / "summary.json").exists()


def test_preroll_runs_the_reservoir_on_the_first_observation_before_the_first_action(tiny):
    """`reservoir.preroll_windows = k`: the step-0 filtered counts are those after k + 1 windows
    of the first observation, from rest (k = 0: the first window alone)."""
    run, _, conds = tiny
    cond = _cond(conds, 1)
    reservoir_cfg = dataclasses.replace(run.agent.reservoir, preroll_windows=2)
    fns = make_train(dataclasses.replace(run.train_config(), agent=dataclasses.replace(run.agent, reservoir=reservoir_cfg)))
    state = fns.init(jax.random.key(5), cond)
    _, _, (_, decision) = jax.jit(fns.episode)(state.weights, state.reservoir, cond, jax.random.key(9))
    obs0, _ = AirHockeyEnv(run.env).reset(jax.random.split(jax.random.key(9))[0], cond.task)  # as `episode` resets
    spikes = enc.encode(obs0, cond.encoder, run.agent.encoder, 20, 1e-3)
    neurons, s = res.init_state(reservoir_cfg), jnp.zeros(reservoir_cfg.n_neurons)
    for _ in range(3):
        neurons, counts = res.run_window(neurons, spikes, state.reservoir, reservoir_cfg)
        s = ro.filter_counts(s, counts, run.agent.readout)
    assert float(s.sum()) > 0
    np.testing.assert_allclose(np.asarray(decision.filtered[0]), np.asarray(s), rtol=1e-6)


def test_sensor_noise_and_delay_reach_the_agent():
    """The observation model's lane values reach what the agent sees: a condition without noise
    or delay in a run that has both is the plain run's, bit for bit; a delay of 2 steps shows the
    observation of 2 steps ago; noise perturbs the puck's variables only."""
    plain = tiny_run(conditions=(LATERAL,))
    delayed = dataclasses.replace(LATERAL, name="delayed", sensor_delay_steps=2)
    noisy = dataclasses.replace(LATERAL, name="noisy", sensor_position_noise_m=0.01, sensor_velocity_noise_mps=0.05)
    mixed = tiny_run(conditions=(LATERAL, delayed, noisy))
    assert not plain.train_config().sensor.enabled and mixed.train_config().sensor.max_delay_steps == 2

    def episode(run, c):
        fns = make_train(run.train_config())
        cond = _cond(conditions_pytree(run), c)
        state = fns.init(jax.random.key(5), cond)
        tr, d = jax.device_get(jax.jit(fns.episode)(state.weights, state.reservoir, cond, jax.random.key(9))[2])
        return {**tr, **d}  # the transition's and the decision's fields

    a, b = episode(plain, 0), episode(mixed, 0)
    for k in ("obs", "seen", "pi", "action", "filtered"):
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)
    np.testing.assert_array_equal(a["seen"][1:], a["obs"][:-1])  # the plain agent sees the last observation
    d = episode(mixed, 1)
    before = np.concatenate([d["seen"][:1], d["obs"][:-1]])  # the table's observation before each step
    np.testing.assert_array_equal(d["seen"][2:], before[:-2])
    np.testing.assert_array_equal(d["seen"][:2], before[[0, 0]])
    n = episode(mixed, 2)
    before = np.concatenate([a["seen"][:1], n["obs"][:-1]])
    valid = n["valid"]
    err = (n["seen"] - before)[valid]
    np.testing.assert_array_equal(err[:, 4:], 0.0)  # the end effector's position is exact
    assert 0.3 < err[:, :2].std() / 0.01 < 3 and 0.3 < err[:, 2:4].std() / 0.05 < 3


def test_mismatch_is_a_lane_value():
    """A condition's `mismatch_cv` reaches its lanes' reservoirs: each lane's draw is the static
    `reservoir.mismatch_cv` of that value (to float32 rounding: batched, XLA fuses the scaling
    differently), 0 gives identical neurons, and a condition without one takes the run's."""
    run = tiny_run(conditions=(ConditionConfig(name="flat", mismatch_cv=0.0), ConditionConfig(name="wide", mismatch_cv=0.5),
                               ConditionConfig(name="default")))
    fns = make_train(run.train_config())
    key = jax.random.key(5)
    lanes = jax.jit(jax.vmap(fns.init, (None, 0)))(key, conditions_pytree(run)).reservoir
    k_res = jax.random.split(key, 3)[0]  # the reservoir's key, as init splits it
    for c, cv in enumerate((0.0, 0.5, run.agent.reservoir.mismatch_cv)):
        lane = jax.tree.map(lambda x: x[c], lanes)
        static = res.init_params(k_res, dataclasses.replace(run.agent.reservoir, mismatch_cv=cv), 60)
        for got, want in zip(jax.tree.leaves(lane), jax.tree.leaves(static)):
            np.testing.assert_allclose(np.asarray(got), np.asarray(want), rtol=1e-6)
    tau = np.asarray(lanes.tau_mem_ms)
    assert np.ptp(tau[0]) == 0 and np.std(tau[1]) > np.std(tau[2]) > 0
    with pytest.raises(ConfigError, match="mismatch_cv must be >= 0"):
        tiny_run(conditions=(ConditionConfig(mismatch_cv=-0.1),)).validate()
