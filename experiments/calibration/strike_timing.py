"""Does the trained policy time its stroke by the puck's speed? Its strokes against the timing oracle.

For each launch speed of CONDITION (a 0.1 m/s grid over its range, from its centre start) and
each seed of a finished run: the greedy policy's (the readout's argmax) first forward step,
whether it then holds forward to the episode's end (an open-loop "wait k, then forward" stroke,
the oracle's form) and whether it succeeds; the sampled policy's success over fresh episodes,
its P(forward) at steps 0, 7 and 14 and its home steps among steps 0-14 (mean over episodes);
and the waits k for which the timing oracle ("wait k control steps at home, then forward",
`difficulty.py`) succeeds at that speed, with the run's own physics. A policy that reads the
speed moves its first forward step with the oracle's window; one that does not keeps one step.

    python experiments/calibration/strike_timing.py RUN_DIR CONDITION [--sampled N]
"""

import argparse

import jax
import jax.numpy as jnp
import numpy as np
from difficulty import WAITS, oracle, speed_grid, starts

from airhockey_jax.analysis.saved import lane_of, load_run
from airhockey_jax.config import ConfigError
from airhockey_jax.task.env import AirHockeyEnv

EARLY_STEPS = 15  # the control steps in which the slowest pucks' strokes must start
SHOWN_STEPS = (0, 7, 14)


def ranges(ks) -> str:
    """'3-5, 9' for the sorted integers ks ('none' if empty)."""
    ks = list(ks)
    if not ks:
        return "none"
    out, lo = [], ks[0]
    for a, b in zip(ks, ks[1:] + [None]):
        if b != a + 1:
            out.append(f"{lo}" if lo == a else f"{lo}-{a}")
            lo = b
    return ", ".join(out)


def main(run_dir: str, condition: str, n_sampled: int) -> None:
    run, runner, _, state, _ = load_run(run_dir)
    S = run.n_seeds
    lanes = np.array([lane_of(run, condition, s)[0] for s in range(S)])
    c = run.conditions[lanes[0] // S]
    pick = lambda tree: jax.tree.map(lambda x: x[lanes], tree)
    st, cond = pick(state), pick(runner.conditions)
    speeds = speed_grid(c)
    ok = oracle(AirHockeyEnv(run.env), starts(c, speeds))

    fns = runner.fns
    keys = jax.random.split(jax.random.fold_in(jax.random.key(run.seed), 20_000_011), n_sampled)

    def at_speed(weights, reservoir, condition, v):
        task = condition.task.replace(speed_min_mps=v, speed_max_mps=v, x_window_m=jnp.zeros_like(v), y_window_m=jnp.zeros_like(v))
        condition = condition.replace(task=task)
        summ, _, (traj, _) = fns.episode(weights, reservoir, condition, keys[0], True)
        fwd = (traj.action == 1) & traj.valid
        first = jnp.where(fwd.any(), jnp.argmax(fwd), -1)
        after = traj.valid & (jnp.arange(fwd.shape[0]) >= first)
        held = fwd.any() & jnp.all(jnp.where(after, fwd, True))
        s_summ, _, (s_traj, s_dec) = jax.vmap(lambda k: fns.episode(weights, reservoir, condition, k, False))(keys)
        early = s_traj.valid[:, :EARLY_STEPS]
        home = ((s_traj.action[:, :EARLY_STEPS] == 0) & early).sum(-1)
        return first, held, summ.success, s_summ.success.mean(), s_dec.p_forward[:, :EARLY_STEPS].mean(0), home.mean()

    f = jax.jit(jax.vmap(jax.vmap(at_speed, (None, None, None, 0)), (0, 0, 0, None)))
    first, held, g_ok, s_ok, p_fwd, home = (np.asarray(x) for x in f(st.weights, st.reservoir, cond, jnp.asarray(speeds, jnp.float32)))

    print(f"{run_dir}: {condition}, start ({c.x_m}, {c.y_m}) m, {S} seeds; greedy first forward step per seed "
          f"(* held forward to the end), the oracle's succeeding waits (of 0-{WAITS[-1]})")
    print("| speed (m/s) | oracle's waits | greedy first forward step per seed | greedy success | sampled success | "
          f"sampled P(forward) at steps {' / '.join(map(str, SHOWN_STEPS))} | sampled home steps in 0-{EARLY_STEPS - 1} |")
    print("|---|---|---|---|---|---|---|")
    for i, v in enumerate(speeds):
        steps = " / ".join(("-" if k < 0 else f"{k}{'*' if hd else ''}") for k, hd in zip(first[:, i], held[:, i]))
        pf = " / ".join(f"{p_fwd[:, i, t].mean():.2f}" for t in SHOWN_STEPS)
        print(f"| {v:.1f} | {ranges(np.flatnonzero(ok[i]))} | {steps} | {100 * g_ok[:, i].mean():.0f} % | "
              f"{100 * s_ok[:, i].mean():.0f} % | {pf} | {home[:, i].mean():.1f} |")
    timed = (first >= 0) & (first <= WAITS[-1]) & held
    in_window = ok[np.arange(len(speeds))[None, :], np.clip(first, 0, WAITS[-1])] & timed
    print(f"greedy strokes inside the oracle's window: {100 * in_window.mean():.0f} %; greedy success "
          f"{100 * g_ok.mean():.0f} %, sampled {100 * s_ok.mean():.0f} %")


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("run_dir")
    ap.add_argument("condition")
    ap.add_argument("--sampled", type=int, default=16, help="sampled-policy episodes per speed and seed")
    a = ap.parse_args()
    try:
        main(a.run_dir, a.condition, a.sampled)
    except ConfigError as e:
        ap.error(str(e))
