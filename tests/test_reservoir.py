"""A single neuron's response, the refractory bound, mismatch statistics, input synapses."""

import dataclasses
import re

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from tiny import BIT_FOR_BIT

from airhockey_jax.agent import reservoir as res
from airhockey_jax.config import ReservoirConfig


def _one_neuron(rate_hz, cfg, duration_ms=1000):
    """Spike count of a neuron driven by one regular input of rate_hz, multiplicity 1 (the window
    as a rolled scan: the forms give the same numbers, test_fused_window_form_gives_the_scan_form_s_numbers)."""
    cfg = dataclasses.replace(cfg, n_neurons=1, mismatch_cv=0.0, window_form="scan", scan_unroll=1)
    p = res.init_params(jax.random.key(0), dataclasses.replace(cfg, fan_in=1, max_multiplicity=1), 1)
    t = jnp.arange(duration_ms + 1) * 1e-3
    cum = jnp.floor(rate_hz * t + 0.5)
    spikes_in = (cum[1:] - cum[:-1])[:, None]
    _, counts = jax.jit(lambda s: res.run_window(res.init_state(cfg), s, p, cfg))(spikes_in)
    return float(counts[0])


def test_rate_rises_with_input_and_is_silent_without():
    cfg = ReservoirConfig()
    rates = [_one_neuron(r, cfg) for r in (0.0, 100.0, 400.0, 600.0, 800.0, 1000.0)]
    assert rates[0] == 0.0 and rates[1] == 0.0  # below rheobase: silent (thresholded current mode)
    assert all(b > a for a, b in zip(rates[2:], rates[3:])), rates  # above it: rate rises with input
    assert 5.0 < rates[3] < 300.0  # a plausible rate for a moderately driven silicon neuron


def test_refractory_period_bounds_the_rate():
    cfg = ReservoirConfig(refractory_ms=4.0, ahp_jump_pA=0.0)
    huge = dataclasses.replace(cfg, weight_pA=1e6)
    count = _one_neuron(1000.0, huge)
    bound = 1000.0 / (cfg.refractory_ms + cfg.dt_ms)  # one spike per refractory period + one step
    assert count <= bound
    assert count >= 0.95 * bound  # and saturating drive reaches it


def test_adaptation_lowers_the_rate():
    base = ReservoirConfig()
    assert _one_neuron(400.0, dataclasses.replace(base, ahp_jump_pA=200.0)) < _one_neuron(400.0, dataclasses.replace(base, ahp_jump_pA=0.0))


def test_mismatch_statistics_as_configured():
    cfg = ReservoirConfig(mismatch_cv=0.15)
    p = res.init_params(jax.random.key(1), cfg, 60)
    for name, nominal in (("tau_mem_ms", cfg.tau_mem_ms), ("threshold_pA", cfg.threshold_pA), ("gain_ratio", cfg.gain_ratio)):
        x = np.asarray(getattr(p, name))
        assert abs(x.mean() / nominal - 1) < 0.03, name
        assert abs(x.std() / x.mean() - 0.15) < 0.02, name
    flat = res.init_params(jax.random.key(1), dataclasses.replace(cfg, mismatch_cv=0.0), 60)
    assert np.all(np.asarray(flat.tau_mem_ms) == cfg.tau_mem_ms)
    # different seeds give different devices
    other = res.init_params(jax.random.key(2), cfg, 60)
    assert not np.allclose(np.asarray(other.tau_mem_ms), np.asarray(p.tau_mem_ms))


def test_input_synapses_fan_in_and_multiplicity():
    cfg = ReservoirConfig(mismatch_cv=0.0)
    p = res.init_params(jax.random.key(3), cfg, 60)
    mult = np.asarray(p.in_multiplicity).T
    assert mult.shape == (1020, 60) and p.in_multiplicity.dtype == jnp.int8
    assert np.all((mult > 0).sum(1) == cfg.fan_in)
    assert mult[mult > 0].min() == 1 and mult.max() == cfg.max_multiplicity
    np.testing.assert_array_equal(np.asarray(p.in_weight_pA), cfg.weight_pA)
    np.testing.assert_array_equal(np.asarray(p.w_in_pA), mult * np.float32(cfg.weight_pA))
    np.testing.assert_array_equal(np.asarray(res.init_params(jax.random.key(3), cfg, 60).in_multiplicity), mult.T)


def test_inhibitory_inputs_flip_the_sign_of_their_share_of_the_same_synapses_and_silence_a_neuron():
    cfg = ReservoirConfig(mismatch_cv=0.0)
    exc = np.asarray(res.init_params(jax.random.key(3), cfg, 60).in_multiplicity)
    mixed = np.asarray(res.init_params(jax.random.key(3), dataclasses.replace(cfg, inhibitory_fraction=0.5), 60).in_multiplicity)
    np.testing.assert_array_equal(np.abs(mixed), exc)  # the same synapses, the same draws
    share = (mixed < 0).sum() / (mixed != 0).sum()
    assert 0.45 < share < 0.55, share
    all_inh = np.asarray(res.init_params(jax.random.key(3), dataclasses.replace(cfg, inhibitory_fraction=1.0), 60).in_multiplicity)
    np.testing.assert_array_equal(all_inh, -exc)
    # an inhibitory input lowers the drive: a neuron driven only through it never fires
    one = dataclasses.replace(cfg, inhibitory_fraction=1.0)
    assert _one_neuron(1000.0, one) == 0.0 and _one_neuron(1000.0, cfg) > 0.0


def test_input_current_forms_against_the_exact_sums():
    """Both forms of the window's input currents against float64 sums of a mismatched reservoir's
    synapses: "multiplicities" is the exact integer sum times the neuron's weight rounded once to
    float32 (bit for bit), "weights" that sum to float32 rounding."""
    cfg = ReservoirConfig(n_neurons=300)
    p = res.init_params(jax.random.key(5), cfg, 60)
    spikes = np.asarray(jax.random.randint(jax.random.key(6), (20, 60), 0, 3), np.float32)
    m, w = np.asarray(p.in_multiplicity, np.int64), np.asarray(p.in_weight_pA, np.float64)
    exact = (spikes.astype(np.int64) @ m) * w[None, :]
    form = lambda f: np.asarray(jax.jit(lambda s: res.input_current(s, p, dataclasses.replace(cfg, input_product=f)))(spikes))
    np.testing.assert_array_equal(form("multiplicities"), exact.astype(np.float32))
    np.testing.assert_allclose(form("weights"), exact, rtol=1e-6)
    assert (spikes @ (m > 0)).max() >= 8  # sums of many synapses, where the roundings could differ


def test_active_inputs_give_the_full_sum_and_nan_beyond_the_bound():
    """The multiplicities' product over the window's active inputs (`max_active`) is the product
    over all inputs bit for bit, in `input_current` and in the fused window's kernel (against
    the scan over all inputs); a window with more active inputs than the bound gets NaN
    currents and counts (in both forms), never a partial sum."""
    cfg = ReservoirConfig(n_neurons=64, noise_pA=100.0, weight_pA=300.0, input_product="multiplicities")
    p = res.init_params(jax.random.key(5), cfg, 60)
    active = np.sort(np.random.default_rng(0).choice(60, 24, replace=False))
    spikes = np.zeros((20, 60), np.float32)
    spikes[:, active] = np.asarray(jax.random.uniform(jax.random.key(6), (20, 24)) < 0.4, np.float32)
    spikes[0, active] = 1.0  # all 24 spike
    full = dataclasses.replace(cfg, compact_inputs=False)
    # the sums compared bit for bit compile at BIT_FOR_BIT's level; the NaN checks at the suite's
    current = lambda c, k, opts=BIT_FOR_BIT: np.asarray(jax.jit(lambda s: res.input_current(s, p, c, k),
                                                                compiler_options=opts)(spikes))
    np.testing.assert_array_equal(current(cfg, 24), current(full, None))
    assert np.isnan(current(cfg, 23, None)).all()
    run = lambda c, form, k, opts=BIT_FOR_BIT: jax.jit(lambda s, key: res.run_window(
        res.init_state(c), s, p, dataclasses.replace(c, window_form=form), key, k), compiler_options=opts)(spikes, jax.random.key(1))
    scan = run(full, "scan", None)
    assert float(scan[1].sum()) > 20
    for a, b in zip(jax.tree.leaves(scan), jax.tree.leaves(run(cfg, "fused", 24))):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    for form in ("scan", "fused"):
        assert np.isnan(np.asarray(run(cfg, form, 23, None)[1])).all()


def test_noise_option():
    cfg = ReservoirConfig(n_neurons=50, noise_pA=200.0, window_form="scan", scan_unroll=1)  # fused: the forms' test
    p = res.init_params(jax.random.key(0), cfg, 60)
    spikes = jnp.zeros((200, 60))
    f = jax.jit(lambda k: res.run_window(res.init_state(cfg), spikes, p, cfg, k)[1])
    a, b = np.asarray(f(jax.random.key(1))), np.asarray(f(jax.random.key(2)))
    assert a.sum() > 0 and not np.array_equal(a, b)
    np.testing.assert_array_equal(a, np.asarray(f(jax.random.key(1))))


def test_fused_window_form_gives_the_scan_form_s_numbers():
    """window_form=fused (the steps written out, one kernel a block of scan_unroll steps) computes
    what the scan computes, bit for bit, whether one_kernel or XLA groups it (fused_kernel):
    states and counts of a noisy, spiking, refractory window, under XLA's grouping (the GPU's) at
    the control step's one block of 20 steps, under one_kernel at 11 steps in blocks of 4 (two
    blocks, the scan over blocks, and a rest of 3)."""
    cfg = ReservoirConfig(n_neurons=40, noise_pA=100.0, weight_pA=300.0)
    p = res.init_params(jax.random.key(0), cfg, 60)
    for n_steps, block in ((20, 20), (11, 4)):
        spikes = (jax.random.uniform(jax.random.key(n_steps), (n_steps, 60)) < 0.3).astype(jnp.float32)
        run = lambda form, kernel="auto": jax.jit(lambda k: res.run_window(res.init_state(cfg), spikes, p, dataclasses.replace(
            cfg, window_form=form, fused_kernel=kernel, scan_unroll=block), k), compiler_options=BIT_FOR_BIT)(jax.random.key(1))
        scan = run("scan")
        assert float(scan[1].sum()) > n_steps and float(scan[1].max()) >= 2  # neurons spike, some more than once
        # XLA's grouping at one block: how the blocks and the rest are cut does not depend on the
        # grouping (a 47-step program in blocks of 20 takes XLA's CPU compiler 40 s under it)
        fused = run("fused", "xla" if n_steps == 20 else "one_kernel")
        for a, b in zip(jax.tree.leaves(scan), jax.tree.leaves(fused)):
            np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    if jax.default_backend() == "cpu":  # the window of a control step as XLA's CPU compiler builds it
        def kernels(form):
            c = dataclasses.replace(cfg, window_form=form, noise_pA=0.0)
            run = jax.jit(lambda s: res.run_window(res.init_state(c), s, p, c), compiler_options={"xla_cpu_use_fusion_emitters": False})
            hlo = run.lower(jnp.zeros((20, 60))).compile().as_text()
            return len(re.findall(r"= \S+ fusion\(", hlo)), len(re.findall(r"= \([^)]*\) fusion\(", hlo))
        (n_scan, _), (n_fused, n_multi) = kernels("scan"), kernels("fused")
        assert n_scan > 10 and n_fused <= 3 and n_multi == 1


def test_partition_connectivity_splits_fan_in_connections_over_distinct_inputs():
    """`connectivity=partition` (the Pong predecessor's `set_all_to_all`): multiplicities 1..4
    drawn until the 8 connections are used, each on its own generator: every neuron's total
    multiplicity is exactly 8, over 2 to 8 distinct inputs (about 3.6 on average); `distinct`
    gives 8 inputs of multiplicity 1..4 each."""
    cfg = ReservoirConfig(n_neurons=4000, mismatch_cv=0.0)
    mult = lambda c: np.asarray(res.init_params(jax.random.key(3), c, 60).in_multiplicity, np.float32).T
    part, dist = mult(dataclasses.replace(cfg, connectivity="partition")), mult(cfg)
    np.testing.assert_array_equal(part.sum(1), 8.0)
    assert set(np.unique(part)) <= {0.0, 1.0, 2.0, 3.0, 4.0}
    n_inputs = (part > 0).sum(1)
    assert n_inputs.min() >= 2 and 3.3 < n_inputs.mean() < 3.9
    np.testing.assert_array_equal((dist > 0).sum(1), 8)
    assert 19.0 < dist.sum(1).mean() < 21.0


def test_numpy_baseline_agent_is_the_jax_agent():
    """The speed baseline's NumPy agent (benchmarks.numpy_baseline.NumpyAgent) computes the JAX agent's windows: the
    same spike counts and filtered counts on the same observations (float64 against float32:
    a count may differ where the membrane lands on the threshold)."""
    from airhockey_jax.agent import encoder as enc
    from airhockey_jax.agent.agent import Agent
    from airhockey_jax.benchmarks.numpy_baseline import NumpyAgent
    from airhockey_jax.config import AgentConfig, TableConfig

    cfg = AgentConfig(reservoir=ReservoirConfig(n_neurons=48, scan_unroll=1))
    agent = Agent(cfg, 0.02)
    params = agent.init_reservoir(jax.random.key(3))
    eparams = enc.make_params(cfg.encoder, TableConfig(), 1.5, 1.0)
    t = np.linspace(0.0, 0.5, 25)[:, None]
    obs = np.concatenate([1.0 + 0 * t, 0.45 - 1.2 * t, 0 * t, -1.2 + 0 * t, 0.7 + 0.5 * t, 0 * t], 1).astype(np.float32)
    observe = lambda st, o: agent.observe(st, o, params, eparams)
    _, counts = jax.jit(lambda o: jax.lax.scan(observe, agent.reset(o[0], params, eparams), o))(jnp.asarray(obs))
    numpy_agent = NumpyAgent(cfg.encoder, cfg.reservoir, cfg.readout, jax.device_get(params), eparams.lo, eparams.hi, 0.02)
    mine = np.stack([numpy_agent.observe(o) for o in obs])
    counts = np.asarray(counts)
    assert counts.mean() > 0.5  # the reservoir is driven
    assert (mine == counts).mean() >= 0.99
    decay = np.exp(-1.0 / cfg.readout.filter_frames)
    filtered = 0.0
    for c in counts:
        filtered = decay * filtered + c
    np.testing.assert_allclose(numpy_agent.filtered, filtered, atol=2.0)


def test_no_reservoir_baseline_reads_the_encoders_counts():
    """`reservoir.model=none`: the readout's input is the encoder's own window counts."""

    from airhockey_jax.agent import encoder as enc
    from airhockey_jax.agent.agent import Agent
    from airhockey_jax.config import AgentConfig, ConfigError, TableConfig

    cfg = AgentConfig(reservoir=ReservoirConfig(n_neurons=60, model="none"))
    cfg.validate()
    agent = Agent(cfg, 0.02)
    params = agent.init_reservoir(jax.random.key(0))
    eparams = enc.make_params(cfg.encoder, TableConfig(), 1.5)
    obs = jnp.array([1.0, 0.3, 0.0, -1.2, 0.7, 0.0])
    state = agent.reset(obs, params, eparams)
    state, counts = agent.observe(state, obs, params, eparams)
    expected = np.asarray(enc.encode(obs, eparams, cfg.encoder, 20, 1e-3)).sum(0)
    np.testing.assert_array_equal(np.asarray(counts), expected)
    assert expected.sum() > 0
    state, _ = agent.observe(state, obs, params, eparams)
    decay = np.exp(-1.0 / cfg.readout.filter_frames)
    np.testing.assert_allclose(np.asarray(state.filtered), (1 + decay) * expected, rtol=1e-6)
    with pytest.raises(ConfigError, match="n_neurons=60"):
        AgentConfig(reservoir=ReservoirConfig(n_neurons=100, model="none")).validate()


def test_rate_reservoir_is_the_spiking_units_rate_without_spikes():
    """`reservoir.model=rate`: a unit's window output is the forward-Euler LIF rate of its drive,
    1 / (t_ref + dt ln(1 - theta / x) / ln(1 - dt / tau_mem)), summed over the window (by hand:
    x = 3 theta, tau_mem = 20 ms, t_ref = 2 ms gives 0.10096 per ms); under the same constant drive
    the spiking unit without adaptation and feedback fires every 2 + ceil(K) steps, so the rate
    unit is its rate with the sub-step timing smoothed; below threshold both are silent."""
    from airhockey_jax.agent.reservoir import lif_rate_per_ms, rate_window

    # the input "spikes" below are real-valued currents through unit weights: the float weights' product
    cfg = ReservoirConfig(n_neurons=16, feedback_gain=0.0, ahp_jump_pA=0.0, scan_unroll=1, input_product="weights")
    params = res.init_params(jax.random.key(0), cfg, 16)
    one = params.replace(threshold_pA=jnp.full(16, 1000.0), tau_mem_ms=jnp.full(16, 20.0), refractory_ms=jnp.full(16, 2.0))
    assert float(lif_rate_per_ms(jnp.float32(3000.0), jax.tree.map(lambda x: x[0], one))) == pytest.approx(0.10096, rel=1e-4)

    drive = np.linspace(0.5, 6.0, 16) * np.asarray(params.threshold_pA)  # x per unit, two below threshold
    i_syn = drive / np.asarray(params.gain_ratio)
    decay = np.exp(-cfg.dt_ms / np.asarray(params.tau_syn_ms))
    p = params.replace(in_multiplicity=jnp.eye(16, dtype=jnp.int8), in_weight_pA=jnp.ones(16))
    T = 400
    in_steady = jnp.asarray(np.tile(i_syn * (1 - decay), (T, 1)), jnp.float32)  # keeps I_syn at i_syn
    state = res.init_state(cfg).replace(i_syn_pA=jnp.asarray(i_syn, jnp.float32))
    _, rate_counts = rate_window(state, in_steady, p, cfg)
    _, spike_counts = res.run_window(state, in_steady, p, cfg)
    rate_counts, spike_counts = np.asarray(rate_counts), np.asarray(spike_counts)

    theta, tau, t_ref = (np.asarray(getattr(params, k)) for k in ("threshold_pA", "tau_mem_ms", "refractory_ms"))
    above = drive > theta
    k = np.log(1 - theta[above] / drive[above]) / np.log(1 - cfg.dt_ms / tau[above])  # steps from reset to threshold
    np.testing.assert_allclose(rate_counts[above], T / (t_ref[above] + k), rtol=2e-3)
    isi = np.ceil(t_ref[above]) + np.ceil(k)  # the spiking unit's interval in whole steps
    np.testing.assert_array_equal(spike_counts[above], np.floor((T - np.ceil(k)) / isi) + 1)  # from rest
    assert (spike_counts[above] <= rate_counts[above] + 1).all() and (rate_counts[above] <= spike_counts[above] * isi / (t_ref[above] + k) + 1).all()
    assert not above.all() and (rate_counts[~above] == 0).all() and (spike_counts[~above] == 0).all()
