"""The speed baseline without JAX: the agent (`NumpyAgent`) and the joint controller in NumPy,
the physics in plain MuJoCo, one lane after another on each CPU core; built from the same config
values as the JAX agent, and checked against it on identical inputs (tests/test_reservoir.py)."""

from __future__ import annotations

import os
import time

import jax
import numpy as np

from airhockey_jax.benchmarks.workload import LAUNCH, LAUNCH_SPEED_MPS
from airhockey_jax.config import EnvConfig, ReservoirConfig


def ik_np(p, arm):
    """NumPy copy of arm.inverse_kinematics, as a user without JAX would write it."""
    l1, l2, l3 = arm.link_lengths_m
    r = np.hypot(*p)
    p = p / max(r, 1e-9) * np.clip(r, arm.ik_min_radius_m, arm.ik_max_radius_m)
    r2 = p @ p
    a, b, c = 4 * l1 * l3, 2 * l2 * (l1 + l3), l1**2 + l2**2 + l3**2 - 2 * l1 * l3 - r2
    cb = np.clip((-b + np.sqrt(max(b * b - 4 * a * c, 0))) / (2 * a), -1, 1)
    q2 = np.arccos(cb)
    psi = np.arctan2(l2 * np.sin(q2) + l3 * np.sin(2 * q2), l1 + l2 * cb + l3 * np.cos(2 * q2))
    return np.array([np.arctan2(p[1], p[0]) - psi, q2, q2])


def numpy_control_step(mujoco, m, d, q_des, qd_filt, cfg: EnvConfig):
    """One control step of the baselines: n_substeps of PD + bias at 1 kHz in NumPy, plain MuJoCo.

    Returns the updated filtered joint velocity.
    """
    arm = cfg.arm
    kp, kd, tlim = np.asarray(arm.kp_Nmprad), np.asarray(arm.kd_Nmsprad), np.asarray(arm.torque_limit_Nm)
    k = arm.velocity_filter_new
    for _ in range(cfg.n_substeps):
        tau = kp * (q_des - d.qpos[:3]) - kd * qd_filt + d.qfrc_bias[:3]
        d.ctrl[:] = np.clip(tau, -tlim, tlim)
        mujoco.mj_step(m, d)
        qd_filt = k * d.qvel[:3] + (1.0 - k) * qd_filt
    return qd_filt


def bench_python_loop(lanes: int, n_steps: int, cfg: EnvConfig, time_cap_s: float = 20.0):
    """Plain MuJoCo + NumPy controller, one lane after another; time-capped and extrapolated."""
    import mujoco

    from airhockey_jax.physics.table import make_model

    m = make_model(cfg)
    arm = cfg.arm
    q_home = ik_np(np.array(cfg.primitives.home_xy_m), arm)
    done_steps, t0 = 0, time.perf_counter()
    rng = np.random.default_rng(0)
    for _ in range(lanes):
        d = mujoco.MjData(m)
        d.qpos[:3] = q_home
        qdf = np.zeros(3)
        for _ in range(n_steps):
            target = np.array(cfg.primitives.forward_xy_m if rng.random() < 0.5 else cfg.primitives.home_xy_m)
            q_des = ik_np(target, arm)  # quintic sampling and feed-forward omitted: a lower bound on cost
            qdf = numpy_control_step(mujoco, m, d, q_des, qdf, cfg)
            done_steps += 1
            if time.perf_counter() - t0 > time_cap_s:
                return done_steps / (time.perf_counter() - t0), True
    return done_steps / (time.perf_counter() - t0), False


class NumpyAgent:
    """`Agent.observe` in NumPy (float64), the baseline's agent: the encoder's regular spike
    trains (`encoder.rates_hz`, `spike_trains`), the reservoir's `neuron_step` (noise off) over
    one control window, and the readout's filter s <- exp(-1 / F) s + counts. `params` is one
    reservoir (`reservoir.ReservoirParams`, host arrays); lo and hi the encoder's ranges (6,).
    tests/test_reservoir.py checks it against the JAX agent on the same observations."""

    def __init__(self, ecfg, rcfg, ocfg, params, lo, hi, control_dt_s: float):
        self.ecfg, self.rcfg = ecfg, rcfg
        self.p = jax.tree.map(lambda x: np.asarray(x, np.float64), params)
        self.w_in = self.p.w_in_pA  # (N, n_inputs)
        self.lo, self.hi = np.asarray(lo, np.float64), np.asarray(hi, np.float64)
        n = ecfg.n_per_variable
        self.centres = self.lo[:, None] + (self.hi - self.lo)[:, None] * np.linspace(0, 1, n)[None]
        self.sigma = ecfg.width_factor * (self.hi - self.lo) / (n - 1)
        self.window = rcfg.window_steps(control_dt_s)
        self.decay = np.exp(-1.0 / ocfg.filter_frames)
        self.dsyn, self.dahp = np.exp(-rcfg.dt_ms / self.p.tau_syn_ms), np.exp(-rcfg.dt_ms / self.p.tau_ahp_ms)
        self.reset()

    def reset(self):
        n = self.w_in.shape[0]
        self.i_mem = np.full(n, self.rcfg.reset_pA)
        self.i_syn, self.i_ahp, self.ref_left, self.filtered = (np.zeros(n) for _ in range(4))

    def observe(self, obs) -> np.ndarray:
        """One control window on obs (6,): the window's spike counts (N,); updates `filtered`."""
        e, r, p = self.ecfg, self.rcfg, self.p
        x = np.clip(np.asarray(obs, np.float64), self.lo, self.hi)
        rates = (e.peak_rate_hz * np.exp(-((x[:, None] - self.centres) ** 2) / (2 * self.sigma[:, None] ** 2))).ravel()
        cum = np.floor(rates[None] * (np.arange(self.window + 1)[:, None] * r.dt_ms * 1e-3) + e.phase)
        spikes_in = cum[1:] - cum[:-1]
        counts = np.zeros_like(self.i_mem)
        for k in range(self.window):
            self.i_syn = self.i_syn * self.dsyn + self.w_in @ spikes_in[k]
            drive = p.gain_ratio * np.maximum(self.i_syn + r.dc_pA - self.i_ahp, 0)
            i_mem = self.i_mem
            fb = r.feedback_gain * i_mem / (1 + np.exp(-(i_mem - r.feedback_threshold_pA) / r.feedback_norm_pA))
            i_mem = np.maximum(i_mem + r.dt_ms / p.tau_mem_ms * (-i_mem + drive + fb), 0)
            active = self.ref_left <= 0
            i_mem = np.where(active, i_mem, r.reset_pA)
            spk = active & (i_mem >= p.threshold_pA)
            self.i_mem = np.where(spk, r.reset_pA, i_mem)
            self.ref_left = np.where(spk, p.refractory_ms, self.ref_left - r.dt_ms)
            self.i_ahp = self.i_ahp * self.dahp + r.ahp_jump_pA * spk
            counts += spk
        self.filtered = self.decay * self.filtered + counts
        return counts


def _numpy_agent_worker(args):
    """One process of the baseline: full agent in NumPy + plain MuJoCo, lanes in turn, time-capped."""
    n_neurons, time_cap_s, seed = args
    import mujoco

    from airhockey_jax.agent import encoder as enc
    from airhockey_jax.agent import reservoir as res
    from airhockey_jax.config import N_OBS, ROBOT_BASE_WORLD_X_M, EncoderConfig, ReadoutConfig
    from airhockey_jax.physics.table import make_model

    cfg, ecfg, rcfg, ocfg = EnvConfig(), EncoderConfig(), ReservoirConfig(n_neurons=n_neurons), ReadoutConfig()
    arm = cfg.arm
    p = jax.device_get(res.init_params(jax.random.key(seed), rcfg, N_OBS * ecfg.n_per_variable))
    m = make_model(cfg)
    rng = np.random.default_rng(seed)
    w = rng.normal(0, ocfg.init_std, (n_neurons, 2))
    ranges = enc.make_params(ecfg, cfg.table, LAUNCH.speed_max_mps, LAUNCH.speed_min_mps)  # the launch's encoder
    agent = NumpyAgent(ecfg, rcfg, ocfg, p, np.asarray(ranges.lo), np.asarray(ranges.hi), cfg.control_dt_s)
    base = np.array([ROBOT_BASE_WORLD_X_M, 0.0])  # robot frame = world - base
    q_home = ik_np(np.array(cfg.primitives.home_xy_m), arm)
    steps, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < time_cap_s:
        d = mujoco.MjData(m)
        d.qpos[:3] = q_home
        d.qpos[3:5] = np.array([LAUNCH.x_m, LAUNCH.y_m]) + base
        d.qvel[4] = -LAUNCH_SPEED_MPS
        agent.reset()
        trace, grad, qdf = np.zeros((n_neurons, 2)), np.zeros((n_neurons, 2)), np.zeros(3)
        for _ in range(cfg.max_steps):
            obs = np.concatenate([d.qpos[3:5] - base, d.qvel[3:5], cfg.primitives.home_xy_m])
            agent.observe(obs)
            s_f = agent.filtered
            z = s_f @ w
            pi = np.exp(z - z.max())
            pi /= pi.sum()
            a = int(rng.random() < pi[1])
            trace = ocfg.gamma * trace + s_f[:, None] * (pi - np.eye(2)[a])[None]
            q_des = ik_np(np.array(cfg.primitives.forward_xy_m if a else cfg.primitives.home_xy_m), arm)
            qdf = numpy_control_step(mujoco, m, d, q_des, qdf, cfg)
            grad += cfg.reward.step_penalty * trace
            steps += 1
    return steps / (time.perf_counter() - t0)


def bench_numpy_agent(n_neurons: int, time_cap_s: float = 20.0, processes: int | None = None):
    """Baseline control steps/s of the agent without JAX, one process per CPU core."""
    import multiprocessing as mp

    n = processes or os.cpu_count() or 1
    # the workers draw their reservoir with JAX on the CPU: on a GPU machine the parent already
    # holds the accelerator's memory, and the baseline must not use it anyway
    saved = os.environ.get("JAX_PLATFORMS")
    os.environ["JAX_PLATFORMS"] = "cpu"
    try:
        with mp.get_context("spawn").Pool(n) as pool:
            rates = pool.map(_numpy_agent_worker, [(n_neurons, time_cap_s, i) for i in range(n)])
    finally:
        if saved is None:
            os.environ.pop("JAX_PLATFORMS")
        else:
            os.environ["JAX_PLATFORMS"] = saved
    return float(sum(rates)), n


