"""Can a linear readout of these features time the stroke at all? A readout fitted to the timing oracle.

For each tuning seed's reservoir and each named condition: run the oracle's stroke ("wait k
control steps at home, then forward", `difficulty.py`, k the middle of the first succeeding
window at that speed) at a 0.02 m/s grid of launch speeds from the condition's centre start,
record the filtered counts s_t that the readout sees, fit readout weights w (no bias, as the
readout has none) to the oracle's actions by L2-regularised logistic regression (printing the
share of w's squared norm along the mean feature direction and the fit's rms logit), and run the
fitted readout in closed loop, greedy and sampled, on fresh starts of the condition. High
closed-loop success means these features can time the stroke and the learning rule is what
falls short; low means the representation does. The untrained agent's start and the default
readout are not used: only the reservoir and encoder of each seed.

    python experiments/calibration/readout_capacity.py CONDITION [CONDITION ...] [--trained RUN_DIR] [-- OVERRIDE ...]

--trained RUN_DIR: the same measures for the trained readouts of a finished run of the same
seeds, conditions and overrides (its `<condition>` lanes, or `<condition>@VARIANT` with
--variant VARIANT), for comparison.

OVERRIDE: Hydra overrides of `+experiment=fidelity_screen` (e.g. `env.table.puck_damping_Nspm=0.0`).
"""

import argparse
import sys

import jax
import jax.numpy as jnp
import numpy as np
import optax
from difficulty import WAITS, oracle, speed_grid, starts

from airhockey_jax.agent.agent import Agent
from airhockey_jax.analysis.saved import lane_of
from airhockey_jax.config import ConfigError
from airhockey_jax.running.experiment import build_run_config, compose
from airhockey_jax.running.runner import Runner
from airhockey_jax.task.env import AirHockeyEnv, play

GRID_MPS = 0.02  # launch-speed grid of the fitted strokes
L2 = 1e-3  # weight decay of the fit, per unit of mean loss
FIT_STEPS = 3000
EPISODES = 64  # closed-loop episodes per seed and mode


def first_window_middles(ok: np.ndarray) -> np.ndarray:
    """k per row of the oracle's (starts, WAITS) table: the middle of the first run of succeeding
    waits (-1 where none succeeds)."""
    ks = []
    for row in ok:
        hits = np.flatnonzero(row)
        if hits.size == 0:
            ks.append(-1)
            continue
        end = hits[0]
        while end + 1 < len(row) and row[end + 1]:
            end += 1
        ks.append((hits[0] + end) // 2)
    return np.array(ks)


def trained_weights(run_dir: str, names, variant, n_seeds: int) -> dict:
    """{condition: [weights (N, 2) per seed]} of a finished run's final state."""
    from airhockey_jax.analysis.saved import load_run

    run, _, _, state, _ = load_run(run_dir)
    if run.n_seeds != n_seeds:
        raise ConfigError(f"{run_dir} has {run.n_seeds} seeds, not {n_seeds}")
    return {name: [np.asarray(state.weights[lane_of(run, f"{name}@{variant}" if variant else name, s)[0]])
                   for s in range(n_seeds)] for name in names}


def main(names, overrides, trained_dir=None, variant=None):
    run = build_run_config(compose(["+experiment=fidelity_screen", *overrides])[0])
    lanes = {name: [lane_of(run, name, s)[0] for s in range(run.n_seeds)] for name in names}
    env, agent = AirHockeyEnv(run.env), Agent(run.agent, run.env.control_dt_s)
    trained = trained_weights(trained_dir, names, variant, run.n_seeds) if trained_dir else None
    runner = Runner(run)
    fresh = runner.init(runner.keys, runner.conditions)
    fns, S = runner.fns, run.n_seeds

    def features(reservoir, condition, start, k):
        """Filtered counts (T, N), oracle actions (T,) and the valid mask along the oracle's stroke."""
        obs0, es = env.reset_to(start[:2], start[2:])
        traj = play(env, es, lambda obs, t: (t >= k).astype(jnp.int32), condition.task)
        seen = jnp.concatenate([obs0[None], traj["obs"][:-1]])  # the observation each action follows
        k_noise = jax.random.split(jax.random.key(0))[1]

        def body(st, obs):
            st, _ = agent.observe(st, obs, reservoir, condition.encoder, k_noise)
            return st, st.filtered

        _, filtered = jax.lax.scan(body, agent.reset(obs0, reservoir, condition.encoder), seen)
        return filtered, traj["action"], traj["valid"]

    def measures(w, X, y, m):
        """Accuracy on the oracle's actions, share of |w|^2 along the mean feature direction, rms logit."""
        z = X @ w
        u = (X * m[:, None]).sum(0)
        u = u / jnp.linalg.norm(u)  # the mean feature direction (the episode-constant part)
        return (((z > 0) == (y > 0)) * m).sum() / m.sum(), (w @ u) ** 2 / (w @ w), jnp.sqrt((z ** 2 * m).sum() / m.sum())

    def fit(X, y, m):
        """w (N,) minimising the mean logistic loss of logit s.w over the masked samples, plus L2 |w|^2."""
        def loss(w):
            z = X @ w
            nll = optax.sigmoid_binary_cross_entropy(z, y.astype(jnp.float32))
            return (nll * m).sum() / m.sum() + L2 * (w ** 2).sum()
        opt = optax.adam(1e-2)

        def body(carry, _):
            w, o = carry
            g = jax.grad(loss)(w)
            u, o = opt.update(g, o, w)
            return (optax.apply_updates(w, u), o), None

        w0 = jnp.zeros(X.shape[-1])
        (w, _), _ = jax.lax.scan(body, (w0, opt.init(w0)), None, length=FIT_STEPS)
        return w

    keys = jax.random.split(jax.random.fold_in(jax.random.key(run.seed), 20_000_013), EPISODES)

    def closed_loop(weights, reservoir, condition):
        run_ = lambda greedy: jax.vmap(lambda k: fns.episode(weights, reservoir, condition, k, greedy)[0]["success"])(keys)
        return run_(True).mean(), run_(False).mean()

    feats, fit_j = jax.jit(jax.vmap(features, (None, None, 0, 0))), jax.jit(fit)
    measures_j, closed_loop_j = jax.jit(measures), jax.jit(closed_loop)
    print("| condition | speeds the oracle hits | seed | fit accuracy (oracle actions) | share of w along the mean features | "
          "rms logit | closed loop, greedy | closed loop, sampled |")
    print("|---|---|---|---|---|---|---|---|")
    for name in names:
        c = run.conditions[lanes[name][0] // S]
        speeds = speed_grid(c, GRID_MPS)
        rows = starts(c, speeds)
        ks = first_window_middles(oracle(env, rows))
        use = ks >= 0
        for s, lane in enumerate(lanes[name]):
            reservoir = jax.tree.map(lambda x: x[lane], fresh.reservoir)
            condition = jax.tree.map(lambda x: x[lane], runner.conditions)
            X, y, m = feats(reservoir, condition, jnp.asarray(rows[use], jnp.float32), jnp.asarray(ks[use]))
            X, y, m = X.reshape(-1, X.shape[-1]), y.reshape(-1), m.reshape(-1).astype(jnp.float32)
            w = fit_j(X, y, m)
            acc, along, logit = measures_j(w, X, y, m)
            weights = jnp.stack([-w / 2, w / 2], axis=1)
            g, p = closed_loop_j(weights, reservoir, condition)
            print(f"| {name} | {use.sum()} of {len(speeds)} (waits {ks[use].min()}-{ks[use].max()} of 0-{WAITS[-1]}) | "
                  f"{run.seed + s} | {100 * float(acc):.1f} % | {100 * float(along):.2f} % | {float(logit):.1f} | "
                  f"{100 * float(g):.0f} % | {100 * float(p):.0f} % |", flush=True)
            if trained is not None:
                wt = trained[name][s][:, 1] - trained[name][s][:, 0]
                acc, along, logit = measures_j(wt, X, y, m)
                print(f"| {name}, trained | | {run.seed + s} | {100 * float(acc):.1f} % | {100 * float(along):.2f} % | "
                      f"{float(logit):.1f} | | |", flush=True)


if __name__ == "__main__":
    argv = sys.argv[1:]
    cut = argv.index("--") if "--" in argv else len(argv)
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("conditions", nargs="+")
    ap.add_argument("--trained", help="a finished run whose trained readouts to measure beside the fitted ones")
    ap.add_argument("--variant", help="the run's readout variant (conditions <name>@VARIANT)")
    a = ap.parse_args(argv[:cut])
    try:
        main(a.conditions, argv[cut + 1:], a.trained, a.variant)
    except ConfigError as e:
        ap.error(str(e))
