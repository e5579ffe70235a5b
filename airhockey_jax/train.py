"""The batched trainer (PureJaxRL style): `make_train(cfg)` returns pure functions.

    fns = make_train(cfg)
    out = jax.jit(fns.train)(key, condition)           # one seed, one condition, all episodes
    jax.vmap(fns.train)(keys, conditions)              # lanes: conditions x seeds flattened, one program

One *update* runs `trials_per_update` episodes side by side with the same readout weights
(paper: update every two trials), sums their e-prop gradients and applies them through optax.
Each control step is the task's episode loop (`task.env.loop_step`) with this agent as its
learner: act = encoder -> 20 ms reservoir -> readout -> sampled action, then 20 physics
substeps, then learn = Eq. 1's sums (`readout.accumulate`) and the trial's `Tally`. A trial's
carry is a `Trial` (the task's `Episode`, the agent's `Learner`); each step yields a
`task.env.Transition` and the agent's `Decision`. Two schedules run the same steps with the
same keys:

* fixed (`auto_reset=False`): each update is a `lax.scan` over the time limit; steps after an
  episode ended are frozen and masked, so every update costs `max_steps` control steps.
* auto-reset (default): one `lax.while_loop` over control steps per chunk; when both trials of
  an update have ended, that seed applies its update and starts its next pair at once, so a
  seed waits only for the longer of its own two trials, never for the time limit or for other
  lanes. It gives the fixed schedule's results (same keys per episode and step). The loop
  runs over a batch of lanes at once (`chunk_lanes`, the sweep's form: one predicate, the lanes'
  step under one `vmap`); `run` and `chunk` are it on a batch of one lane.

`init` and `run` expose the loop in chunks for checkpointing: running n chunks of k updates
gives exactly the result of one run of n k updates. `chunk` is the sweep's one program: the
auto-reset loop either trains (as `run`) or, with `evaluating` set, plays evaluation episodes
with the weights fixed (as `episode` does, from the same keys), so the step is traced and
compiled once for both.
"""

from __future__ import annotations

import math
from typing import Callable, NamedTuple

import chex
import jax
import jax.numpy as jnp
import numpy as np
import optax

from airhockey_jax.agent import encoder as enc
from airhockey_jax.agent import readout as ro
from airhockey_jax.agent import reservoir as res
from airhockey_jax.agent import sensor as sensor_lib
from airhockey_jax.agent.agent import Agent, AgentState
from airhockey_jax.config import RunConfig, TrainConfig, readout_of
from airhockey_jax.task.env import AirHockeyEnv, Episode, TaskParams, Transition, loop_step, start, task_params
from airhockey_jax.tree import tree_where


@chex.dataclass
class Condition:
    """One experimental condition: puck start distribution, encoder ranges and the learning
    rule's settings (so learner variants, too, are lanes of one program)."""

    task: TaskParams
    encoder: enc.EncoderParams
    rule: ro.RuleParams
    sensor: sensor_lib.SensorParams
    mismatch_cv: jnp.ndarray  # () the reservoir's device mismatch (lane value)


def conditions_pytree(run: RunConfig) -> Condition:
    """The run's conditions stacked along a leading axis (for vmap): each one's task, encoder
    ranges, rule settings and observation model."""
    slots = max(len(c.speeds_mps) for c in run.conditions)
    conds = [Condition(task=task_params(run.env, c, slots),
                       encoder=enc.make_params(run.agent.encoder, run.env.table, c.speed_max_mps, c.speed_min_mps,
                                               math.radians(c.heading_deg)),
                       rule=ro.rule_params(readout_of(run.agent.readout, c)),
                       sensor=sensor_lib.make_params(c.sensor_position_noise_m, c.sensor_velocity_noise_mps,
                                                     c.sensor_delay_steps),
                       mismatch_cv=jnp.float32(run.agent.reservoir.mismatch_cv if c.mismatch_cv is None else c.mismatch_cv))
             for c in run.conditions]
    return jax.tree.map(lambda *xs: jax.device_put(np.stack([np.asarray(x) for x in xs])), *conds)  # stacked on the host


@chex.dataclass
class TrainState:
    weights: jnp.ndarray  # (N, 2) readout
    opt_state: optax.OptState
    reservoir: res.ReservoirParams
    key: jnp.ndarray
    updates_done: jnp.ndarray  # int32
    baseline: jnp.ndarray  # () running mean of the episode return (stays 0 unless the rule's baseline_rate > 0)


@chex.dataclass
class Tally:
    """A trial's summary so far (and, stacked, the per-episode metrics of a run)."""

    success: jnp.ndarray  # bool
    ret: jnp.ndarray  # the return, sum of Eq. 2's rewards
    length: jnp.ndarray  # int32 control steps
    nan_step: jnp.ndarray  # int32, the first control step with non-finite physics, or -1
    p_forward_sum: jnp.ndarray  # sum of P(forward) over the trial's control steps (the live curves' mean policy)

    @staticmethod
    def start() -> "Tally":
        """A trial's summary before its first control step."""
        return Tally(success=jnp.zeros((), bool), ret=jnp.zeros(()), length=jnp.zeros((), jnp.int32),
                     nan_step=jnp.full((), -1, jnp.int32), p_forward_sum=jnp.zeros(()))

    def count(self, t, tr: Transition, p_forward) -> "Tally":
        """The summary after control step t, from its transition (masked once the trial ended)
        and the policy's P(forward)."""
        first_bad = tr.valid & ~tr.finite & (self.nan_step < 0)
        return Tally(success=self.success | tr.success, ret=self.ret + tr.reward,
                     length=self.length + tr.valid.astype(jnp.int32),
                     nan_step=jnp.where(first_bad, jnp.asarray(t, jnp.int32), self.nan_step),
                     p_forward_sum=self.p_forward_sum + jnp.where(tr.valid, p_forward, 0.0))


@chex.dataclass
class Learner:
    """The agent's side of a trial's loop carry (the task's side is a `task.env.Episode`)."""

    history: jnp.ndarray  # (max_delay + 1, 6) the sensor's last observations (agent/sensor.py)
    agent: AgentState
    rule: ro.RuleState  # Eq. 1's sums so far
    tally: Tally


@chex.dataclass
class Decision:
    """The agent's side of one control step: what it saw and its policy."""

    seen: jnp.ndarray  # (6,) the observation the agent acted on (after the sensor model)
    pi: jnp.ndarray  # (2,) the softmax policy
    filtered: jnp.ndarray  # (N,) the filtered spike counts s the readout read

    @property
    def p_forward(self) -> jnp.ndarray:
        return self.pi[..., 1]


@chex.dataclass
class EvalSteps:
    """The per-step fields of an evaluation episode that the figures read (Fig. 2a/b)."""

    p_forward: jnp.ndarray  # P(forward) of the policy
    distance_m: jnp.ndarray  # mallet-puck distance after the step
    valid: jnp.ndarray  # the step belongs to the episode
    action: jnp.ndarray
    success: jnp.ndarray

    @classmethod
    def of(cls, tr: Transition, d: Decision) -> "EvalSteps":
        return cls(p_forward=d.p_forward, distance_m=tr.distance_m, valid=tr.valid, action=tr.action, success=tr.success)


@chex.dataclass
class Evaluation:
    """Evaluation episodes played by `chunk` (fixed weights): their summaries and per-step
    records, stacked (pairs, trials_per_update[, steps]); pair p's trial j is episode p k + j.
    A step after its episode ended is not `valid` (the auto-reset loop leaves its fields zero)."""

    summary: Tally
    steps: EvalSteps

    def episodes(self, n: int) -> tuple:
        """(summaries, steps) over the first n episodes, episode-major (n[, steps])."""
        flat = lambda x: x.reshape(-1, *x.shape[2:])[:n]
        return jax.tree.map(flat, self.summary), jax.tree.map(flat, self.steps)


@chex.dataclass
class Trial:
    """The carry of one trial from control step to control step."""

    episode: Episode
    learner: Learner


@chex.dataclass
class Pair:
    """The auto-reset schedule's carry for the trials of one update, side by side."""

    trials: Trial  # stacked over trials_per_update
    k_steps: jnp.ndarray  # (trials,) step keys
    key: jnp.ndarray  # the state's key after drawing this pair's trial keys
    t: jnp.ndarray  # (trials,) int32 control steps done


class TrainFns(NamedTuple):
    init: Callable  # (key, condition) -> TrainState
    run: Callable  # (state, condition, n_updates) -> (state, metrics)   [n_updates static]
    train: Callable  # (key, condition) -> (state, metrics)   all cfg.n_updates
    episode: Callable  # (weights, reservoir, condition, key, greedy=False) -> (Tally, RuleState, (Transition, Decision))
    chunk: Callable  # (state, condition, n_updates, n_eval, eval_key, evaluating) -> (state, metrics, Evaluation)
    chunk_lanes: Callable  # `chunk` of a batch of lanes (states and conditions on axis 0; the sweep's program)


def vary_with(tree, ref):
    """`tree` unchanged in value, but varying wherever the scalar `ref` varies under `vmap`: a
    loop whose carry starts as constants (zeros, counters) and becomes batched after one step
    makes JAX's scan and while-loop batching rules re-batch the whole body until the carry's
    batching settles (one pass more for each level of vmap); a carry batched from the start
    settles in one pass (tracing time only)."""
    varies = ref == ref  # True (or False for NaN): either way `where` returns the leaf itself
    return jax.tree.map(lambda x: jnp.where(varies, x, x), tree)


def make_train(cfg: TrainConfig) -> TrainFns:
    """The trainer's pure functions for `cfg`, validated here, where its program is built (the
    env, the agent and the run's length; nothing below validates again)."""
    cfg.validate()
    env = AirHockeyEnv(cfg.env)
    agent = Agent(cfg.agent, cfg.env.control_dt_s)
    rcfg, ocfg = cfg.agent.reservoir, cfg.agent.readout
    optimizer = ro.make_optimizer(ocfg)
    n_steps = cfg.env.max_steps
    k_trials = ocfg.trials_per_update

    def tallies(n: int) -> Tally:
        """n rows of zero per-trial summaries, (n, trials_per_update), `Tally.start`'s dtypes."""
        return jax.tree.map(lambda z: jnp.zeros((n, k_trials), z.dtype), Tally.start())

    def no_evaluation(n_eval: int) -> Evaluation:
        """The zero `Evaluation` of n_eval episodes: (pairs, trials_per_update[, steps])."""
        shape = (-(-n_eval // k_trials), k_trials, n_steps)
        return Evaluation(summary=tallies(shape[0]), steps=EvalSteps(
            p_forward=jnp.zeros(shape, jnp.float32), distance_m=jnp.zeros(shape, jnp.float32),
            valid=jnp.zeros(shape, bool), action=jnp.zeros(shape, jnp.int32), success=jnp.zeros(shape, bool)))

    def init(key, condition: Condition) -> TrainState:
        k_res, k_w, k_run = jax.random.split(key, 3)
        weights = agent.init_weights(k_w)
        reservoir = agent.init_reservoir(k_res, condition.mismatch_cv)
        return TrainState(weights=weights, opt_state=optimizer.init(weights), reservoir=reservoir, key=k_run,
                          updates_done=jnp.zeros((), jnp.int32), baseline=jnp.zeros((), jnp.float32))

    def trial_start(key, condition: Condition, weights, reservoir: res.ReservoirParams):
        """Reset of one trial: its carry and its step key (as `episode` splits the trial key).
        Pre-roll window i draws its noise from step key n_steps + i, a key no control step uses."""
        k_reset, k_steps = jax.random.split(key)
        obs, env_state = env.reset(k_reset, condition.task)
        window_keys = [jax.random.fold_in(k_steps, n_steps + i) for i in range(rcfg.preroll_windows)]
        learner = Learner(history=sensor_lib.reset(obs, cfg.sensor),
                          agent=agent.reset(obs, reservoir, condition.encoder, window_keys),
                          rule=ro.RuleState.start(weights), tally=Tally.start())
        carry = Trial(episode=start(env, env_state, obs), learner=learner)
        return vary_with(carry, jax.random.key_data(k_steps)[0]), k_steps

    def loop_body(k_steps, weights, reservoir: res.ReservoirParams, condition: Condition, greedy=False):
        """The episode loop's body (`task.env.loop_step`) for this agent: act = sensor, encoder,
        reservoir window, readout and sampled action; learn = Eq. 1's sums and the trial's tally."""

        def act(lr: Learner, ep: Episode, t):
            k_step = jax.random.fold_in(k_steps, t)
            history, seen = lr.history, ep.obs
            if cfg.sensor.enabled:  # static: a run without noisy or delayed conditions has no sensor model
                history, seen = sensor_lib.observe(lr.history, ep.obs, condition.sensor, jax.random.fold_in(k_step, 1),
                                                   cfg.sensor)
                history = jnp.where(ep.ended, lr.history, history)
            agent_state, pi, action = agent.act(lr.agent, seen, weights, reservoir, condition.encoder, k_step, greedy)
            return lr.replace(history=history, agent=agent_state), action, Decision(seen=seen, pi=pi,
                                                                                  filtered=agent_state.filtered)

        def learn(lr: Learner, tr: Transition, d: Decision, t):
            rule = ro.accumulate(lr.rule, d.pi, tr.action, d.filtered, tr.reward, tr.valid, ocfg.gamma)
            return lr.replace(rule=rule, tally=lr.tally.count(t, tr, d.p_forward))

        body = loop_step(env, act, learn, condition.task)

        def trial_step(c: Trial, t):
            (ep, lr), out = body((c.episode, c.learner), t)
            return Trial(episode=ep, learner=lr), out

        return trial_step

    def episode(weights, reservoir: res.ReservoirParams, condition: Condition, key, greedy: bool = False):
        """One trial with fixed weights: (summary, Eq. 1's sums, (transitions, decisions) stacked
        over steps); `greedy` (a bool, may be traced) takes the most probable action at every step
        instead of sampling."""
        carry0, k_steps = trial_start(key, condition, weights, reservoir)
        last, traj = jax.lax.scan(loop_body(k_steps, weights, reservoir, condition, greedy), carry0, jnp.arange(n_steps))
        return last.learner.tally, last.learner.rule, traj

    def trial_keys(state: TrainState):
        key, k_ep = jax.random.split(state.key)
        return key, jax.random.split(k_ep, ocfg.trials_per_update)

    def apply_grads(state: TrainState, acc: ro.RuleState, returns, key, rule: ro.RuleParams) -> TrainState:
        """Eq. 1 over the update's trials (`readout.apply`; `acc` stacked over trials)."""
        weights, opt_state, baseline = ro.apply(optimizer, rule, acc, returns, state.weights, state.opt_state,
                                                state.baseline, state.updates_done)
        return state.replace(weights=weights, opt_state=opt_state, key=key, updates_done=state.updates_done + 1,
                             baseline=baseline)

    def update(state: TrainState, condition: Condition, reservoir: res.ReservoirParams):
        """One update of trials_per_update trials on `reservoir` (the state's, its input weights formed)."""
        key, keys = trial_keys(state)
        summary, acc, _ = jax.vmap(episode, (None, None, None, 0))(state.weights, reservoir, condition, keys)
        return apply_grads(state, acc, summary.ret, key, condition.rule), summary

    def run_fixed(state: TrainState, condition: Condition, n_updates: int):
        reservoir = res.formed(state.reservoir)  # once a run: the reservoir does not learn
        return jax.lax.scan(lambda s, _: update(s, condition, reservoir), state, None, length=n_updates)

    def run_auto_reset(states: TrainState, conditions: Condition, n_updates: int, n_eval: int = 0, eval_key=None,
                       evaluating=False):
        """The auto-reset loop over a batch of lanes (every leaf's axis 0 a lane): one
        `while_loop` whose body is the lanes' step under one `vmap`, run while any lane is
        unfinished; a lane that finished first steps on with its results masked. (A `vmap` of a
        per-lane loop would select each lane's whole carry at every step: JAX's lowering of a
        batched predicate.) Training: n_updates updates a lane. `evaluating` (a traced bool, the
        same for every lane): n_eval episodes a lane with its weights fixed instead, in pairs of
        trials_per_update; episode j's trial key is the j-th of `split(eval_key, n_eval)`, as in
        `episode`, and its per-step records are kept (`Evaluation`); the states are returned as given."""
        k = k_trials
        n_pairs = -(-n_eval // k)
        start_trials = jax.vmap(trial_start, (0, None, None, None))
        eval_keys = jax.random.split(eval_key, n_eval) if n_eval else None
        last = jnp.where(evaluating, n_pairs, n_updates)

        def new_pair(st, p, condition: Condition, reservoir: res.ReservoirParams):
            """Pair p's trials: its update's trial keys, or when evaluating episodes p k .. p k + k - 1."""
            key, keys = trial_keys(st)
            if n_eval:
                picked = eval_keys[jnp.minimum(p * k + jnp.arange(k), n_eval - 1)]  # an odd n_eval repeats the last
                keys, key = tree_where(evaluating, picked, keys), tree_where(evaluating, st.key, key)
            trials, k_steps = start_trials(keys, condition, st.weights, reservoir)
            return Pair(trials=trials, k_steps=k_steps, key=key, t=jnp.zeros(k, jnp.int32))

        def record(ev: Evaluation, p, t, out, tally, both):
            """The evaluation's step t of pair p, and its summaries once both trials ended; a pair
            p out of range (n_pairs: training) writes nothing."""
            put = lambda buf, v: buf.at[p, :, t].set(v, mode="drop")
            ev = ev.replace(steps=jax.tree.map(put, ev.steps, EvalSteps.of(*out)))
            row = jnp.where(both, p, n_pairs)
            return ev.replace(summary=jax.tree.map(lambda m, v: m.at[row].set(v, mode="drop"), ev.summary, tally))

        def lane_start(state: TrainState, condition: Condition):
            reservoir = res.formed(state.reservoir)  # once a chunk: the reservoir does not learn
            carry = (state, new_pair(state, 0, condition, reservoir), tallies(n_updates), no_evaluation(n_eval),
                     jnp.zeros((), jnp.int32))
            return vary_with(carry, jax.random.key_data(state.key)[0]), reservoir

        def lane_step(carry, condition: Condition, reservoir: res.ReservoirParams):
            st, pair, metrics, ev, i = carry
            active = i < last  # False for a lane that finished before others of its batch
            trials, out = jax.vmap(lambda c, t, k: loop_body(k, st.weights, reservoir, condition)(c, t))(
                pair.trials, pair.t, pair.k_steps)
            both = trials.episode.ended.all()
            tally = trials.learner.tally
            if n_eval:
                ev = record(ev, jnp.where(evaluating, i, n_pairs), pair.t[0], out, tally, both)
            pair = pair.replace(trials=trials, t=pair.t + 1)
            # the update and the next pair are computed every step and kept only where both ended
            st2 = apply_grads(st, trials.learner.rule, tally.ret, pair.key, condition.rule)
            metrics2 = jax.tree.map(lambda m, v: m.at[i].set(v), metrics, tally)
            learned = both & jnp.logical_not(evaluating) & active
            st = tree_where(learned, st2, st)
            return (st, tree_where(both, new_pair(st, i + 1, condition, reservoir), pair),
                    tree_where(learned, metrics2, metrics), ev, i + (both & active).astype(jnp.int32))

        carry, reservoirs = jax.vmap(lane_start)(states, conditions)
        states, _, metrics, ev, _ = jax.lax.while_loop(lambda c: (c[4] < last).any(),
                                                       lambda c: jax.vmap(lane_step)(c, conditions, reservoirs), carry)
        return states, metrics, ev

    def one_lane(f):
        """A function of lanes (`run_auto_reset`, `chunk_lanes`) on one lane: a batch of one."""
        def g(state, condition, *args):
            add = lambda tree: jax.tree.map(lambda x: x[None], tree)
            return jax.tree.map(lambda x: x[0], f(add(state), add(condition), *args))
        return g

    def run(state: TrainState, condition: Condition, n_updates: int):
        """n_updates updates; metrics arrays are (n_updates, trials_per_update), by `Tally` field."""
        if cfg.auto_reset:
            state, metrics, _ = one_lane(run_auto_reset)(state, condition, n_updates)
        else:
            state, metrics = run_fixed(state, condition, n_updates)
        return state, dict(metrics.items())

    def chunk(state: TrainState, condition: Condition, n_updates: int, n_eval: int, eval_key, evaluating):
        """One program for training and evaluation (n_updates, n_eval static; `evaluating` traced):
        training, (state after n_updates updates, metrics as `run`'s, an `Evaluation` of zeros);
        evaluating, (the state as given, zero metrics, n_eval episodes' `Evaluation`). The
        auto-reset loop shares its step between the two; the fixed schedule branches (`lax.cond`)
        between `run` and `episode`s, so there the step compiles twice."""
        if cfg.auto_reset:
            return one_lane(chunk_lanes)(state, condition, n_updates, n_eval, eval_key, evaluating)

        def trained(state):
            state, metrics = run(state, condition, n_updates)
            return state, metrics, no_evaluation(n_eval)

        def evaluated(state):
            keys = jax.random.split(eval_key, n_eval)
            pad = jnp.minimum(jnp.arange(-(-n_eval // k_trials) * k_trials), n_eval - 1)
            summ, _, (tr, d) = jax.vmap(episode, (None, None, None, 0))(state.weights, res.formed(state.reservoir), condition,
                                                                        keys[pad])
            pairs = lambda x: x.reshape(-1, k_trials, *x.shape[1:])
            ev = Evaluation(summary=jax.tree.map(pairs, summ), steps=jax.tree.map(pairs, EvalSteps.of(tr, d)))
            return state, dict(tallies(n_updates).items()), ev

        return jax.lax.cond(evaluating, evaluated, trained, state)

    def chunk_lanes(states: TrainState, conditions: Condition, n_updates: int, n_eval: int, eval_key, evaluating):
        """`chunk` of a batch of lanes: the auto-reset loop over all of them at once (`run_auto_reset`);
        the fixed schedule, `chunk` vmapped."""
        if cfg.auto_reset:
            states, metrics, ev = run_auto_reset(states, conditions, n_updates, n_eval, eval_key, evaluating)
            return states, dict(metrics.items()), ev
        return jax.vmap(chunk, (0, 0, None, None, None, None))(states, conditions, n_updates, n_eval, eval_key, evaluating)

    def train(key, condition: Condition):
        return run(init(key, condition), condition, cfg.n_updates)

    return TrainFns(init=init, run=run, train=train, episode=episode, chunk=chunk, chunk_lanes=chunk_lanes)
