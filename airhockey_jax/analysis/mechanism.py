"""Why the paper's rule learns a condition's bias and not its timing: the readout's geometry, measured.

    python -m airhockey_jax.analysis.mechanism RUN_DIR --direction-variant damped --out DIR
    python -m airhockey_jax.analysis.mechanism RUN_DIR --conditions speed_0.7-0.9 --variant eq1 --trained --out DIR

For each condition and seed of a finished run, the agent (its initial readout, or with
--trained its final one) plays `updates` x trials_per_update trials with fixed weights, and the
recorded filtered counts s_t, policies and Eq. 1 sums give, in the space of the logit of
forward, z = s . d with d = w_forward - w_home (all that the two-unit softmax policy depends on):

* u = m / |m|, m the mean of s over the trials' control steps: the common mode of the features;
* the empirical Fisher F = <p (1 - p) s s^T> (p = P(forward)), its spectrum and the share of its
  trace along u, u^T F u / tr F (the curvature of the policy along the bias direction);
* the share of the second moment <s s^T> along u (the part of s a linear readout sees as a bias);
* Eq. 1's update of d per update, g = G_home - G_forward summed over the update's trials
  (Delta d = alpha g, `readout.apply` with plain SGD): its projections on u and on a timing
  direction v (unit, orthogonal to u), their means, spreads and signal-to-noise ratios;
* the logit steps they make per unit alpha: along u, the mean state's logit moves by
  (g . u) |m| (rms over updates: `bias_step`); along v, the states' logit spread grows by
  (g . v) sigma_v, sigma_v the spread of s . v over the steps (mean over updates: `timing_step`);
* rho = timing_step / bias_step: how many logits of timing Eq. 1 learns per logit its bias moves.
  A step size alpha that keeps the bias stable (alpha bias_step well below 1 logit per update)
  learns a timing logit in about 1 / (rho alpha bias_step) updates: rho is the conditioning of
  Eq. 1 on this task, independent of alpha and of the counts' scale (s -> c s scales both steps
  by c^2).

The timing direction v is the change of the readout of another variant of the same run
(--direction-variant, e.g. the mean-direction-damped rule, which learns the ranges) from its
start, d_final - d_initial, with its component along u removed. Without it, only the u
measures are reported.

Writes into --out `mechanism.json` (per condition and seed, and their means), `mechanism.md`
(a table) and one figure per condition, `mechanism_<condition>.png`.
"""

from __future__ import annotations

import argparse
import json
import os
from typing import NamedTuple

import jax
import numpy as np

from airhockey_jax.analysis.saved import load_run, read_run
from airhockey_jax.config import ConfigError
from airhockey_jax.running import rundir

RECORD_KEY = 30_000_023  # fold-in of the run's seed for the recorded trials' keys (no training or evaluation key)
SPECTRUM = 64  # leading eigenvalues kept per lane


def _mean(values) -> float:
    """The mean of the finite values, NaN where there are none (no timing direction)."""
    v = np.asarray(values, np.float64)
    v = v[np.isfinite(v)]
    return float(v.mean()) if v.size else float("nan")


class Mechanism(NamedTuple):
    """One lane's measures (module docstring); the v fields are NaN without a timing direction."""

    steps: int  # control steps recorded
    mean_norm: float  # |m|
    second_moment_share_u: float  # u^T <s s^T> u / tr <s s^T>
    fisher_share_u: float  # u^T F u / tr F
    fisher_top_overlap_u: float  # |e_1 . u|, e_1 F's leading eigenvector
    fisher_spectrum: np.ndarray  # (<= SPECTRUM,) leading eigenvalues of F / tr F, descending
    participation_ratio: float  # (tr C)^2 / tr C^2 of the centred covariance C: its effective dimension
    snr_u: float  # mean / std over updates of g . u
    snr_v: float  # mean / std over updates of g . v
    bias_step: float  # rms over updates of (g . u) |m|: the mean state's logit step per unit alpha
    timing_step: float  # mean over updates of (g . v) sigma_v: the logit spread's step along v per unit alpha
    sigma_v: float  # std of s . v over the steps
    rho: float  # timing_step / bias_step
    proj_u: np.ndarray  # (updates,) (g . u) |m|
    proj_v: np.ndarray  # (updates,) (g . v) sigma_v


def measure(filtered, valid, p_forward, grads, direction, trials_per_update: int) -> Mechanism:
    """The measures of one lane from its recorded trials: filtered (M, T, N) counts, valid (M, T)
    steps, p_forward (M, T), grads (M, N) each trial's g = G_home - G_forward, direction (N,) or
    None; the M trials form M // trials_per_update consecutive updates (float64 throughout)."""
    s = np.asarray(filtered, np.float64)[np.asarray(valid, bool)]  # (steps, N)
    p = np.asarray(p_forward, np.float64)[np.asarray(valid, bool)]
    n_steps, n = s.shape
    if n_steps < 2:
        raise ConfigError(f"only {n_steps} control steps were recorded; raise --updates")
    m = s.mean(0)
    m_norm = float(np.linalg.norm(m))
    u = m / max(m_norm, 1e-300)
    second = s.T @ s / n_steps
    fisher = (s * (p * (1.0 - p))[:, None]).T @ s / n_steps
    evals, evecs = np.linalg.eigh(fisher)
    tr_f = float(np.trace(fisher))
    cov = second - np.outer(m, m)
    updates = len(grads) // trials_per_update
    g = np.asarray(grads, np.float64)[: updates * trials_per_update].reshape(updates, trials_per_update, n).sum(1)
    pu = g @ u
    snr = lambda x: float(x.mean() / x.std()) if x.std() > 0 else float("nan")
    nan = float("nan")
    if direction is not None:
        v = np.asarray(direction, np.float64)
        v = v - (v @ u) * u
        v = v / max(np.linalg.norm(v), 1e-300)
        sigma_v = float((s @ v).std())
        pv = (g @ v) * sigma_v
        snr_v, timing, proj_v = snr(g @ v), float(pv.mean()), pv
    else:
        sigma_v, snr_v, timing, proj_v = nan, nan, nan, np.full(updates, nan)
    bias = float(np.sqrt(((pu * m_norm) ** 2).mean()))
    return Mechanism(
        steps=int(n_steps), mean_norm=m_norm, second_moment_share_u=float(u @ second @ u / np.trace(second)),
        fisher_share_u=float(u @ fisher @ u / tr_f), fisher_top_overlap_u=float(abs(evecs[:, -1] @ u)),
        fisher_spectrum=evals[::-1][:SPECTRUM] / tr_f, participation_ratio=float(np.trace(cov) ** 2 / (cov * cov).sum()),
        snr_u=snr(pu), snr_v=snr_v, bias_step=bias, timing_step=timing, sigma_v=sigma_v,
        rho=timing / bias if bias > 0 else nan, proj_u=pu * m_norm, proj_v=proj_v)


def logit_update(grad) -> np.ndarray:
    """g = G_home - G_forward of Eq. 1's sums G (..., N, 2): Eq. 1 moves d = w_forward - w_home
    by alpha g (Delta w_k = -alpha G_k)."""
    grad = np.asarray(grad)
    return grad[..., 0] - grad[..., 1]


def record(runner, weights, reservoir, conditions, key, n_trials: int):
    """n_trials trials of each given lane with fixed weights (the training episode, sampled
    actions): host arrays filtered (L, M, T, N), valid (L, M, T), p_forward (L, M, T), grads (L, M, N)."""
    keys = jax.random.split(key, n_trials)
    play = jax.vmap(runner.fns.episode, (None, None, None, 0))
    lanes = jax.jit(jax.vmap(lambda w, r, c: play(w, r, c, keys)))
    _, rule, (tr, d) = lanes(weights, reservoir, conditions)
    return (np.asarray(d.filtered), np.asarray(tr.valid), np.asarray(d.pi[..., 1]), logit_update(rule.grad))


def _lane_names(run, names, variant):
    have = [c.name for c in run.conditions]
    wanted = [f"{n}@{variant}" if variant else n for n in names]
    missing = [n for n in wanted if n not in have]
    if missing:
        raise ConfigError(f"the run has no condition(s) {missing}; it has {have}")
    return [have.index(n) for n in wanted]


def analyse(run_dir: str, names=None, variant=None, direction_variant=None, trained: bool = False,
            updates: int = 32, out_dir: str | None = None, log=print, compilation_cache: bool = False) -> dict:
    """The measures (module docstring) of conditions `names` (default: every condition of the
    run's `variant`, or of the plain run) of the finished run in run_dir; written into out_dir."""
    if updates < 2:
        raise ConfigError(f"updates must be >= 2 (a spread over updates), got {updates}")
    run = read_run(run_dir)
    if names is None:
        plain = [c.name for c in run.conditions]
        names = [n.split("@")[0] for n in plain if (n.split("@")[1] if "@" in n else None) == variant]
    idx = _lane_names(run, names, variant)
    d_idx = _lane_names(run, names, direction_variant) if direction_variant else None
    if out_dir is not None:
        rundir.check_output(out_dir, directory=True)
    run, runner, fresh, state, _ = load_run(run_dir, compilation_cache, run)
    S, k = run.n_seeds, run.agent.readout.trials_per_update
    key = jax.random.fold_in(jax.random.key(run.seed), RECORD_KEY)
    d_of = lambda st, lanes: np.asarray(st.weights)[lanes][..., 1] - np.asarray(st.weights)[lanes][..., 0]
    results = {}
    for ci, (name, c) in enumerate(zip(names, idx)):
        lanes = np.arange(c * S, (c + 1) * S)
        pick = lambda tree: jax.tree.map(lambda x: x[lanes], tree)
        st = state if trained else fresh
        f, valid, p, g = record(runner, pick(st.weights), pick(fresh.reservoir), pick(runner.conditions), key, updates * k)
        if d_idx is not None:
            d_lanes = np.arange(d_idx[ci] * S, (d_idx[ci] + 1) * S)
            dirs = d_of(state, d_lanes) - d_of(fresh, d_lanes)
        per_seed = [measure(f[s], valid[s], p[s], g[s], dirs[s] if d_idx is not None else None, k) for s in range(S)]
        results[name] = per_seed
        log(f"{name}: rho {_mean([x.rho for x in per_seed]):.3g}, Fisher share along u "
            f"{_mean([x.fisher_share_u for x in per_seed]):.3f}, SNR u {_mean([x.snr_u for x in per_seed]):.2f}, "
            f"v {_mean([x.snr_v for x in per_seed]):.2f}, bias step {_mean([x.bias_step for x in per_seed]):.3g}")
    out = _as_json(results, dict(run_dir=os.path.normpath(run_dir), variant=variant, direction_variant=direction_variant,
                                 weights="trained" if trained else "initial", updates=updates, trials_per_update=k,
                                 seeds=[run.seed + s for s in range(S)]))
    if out_dir is not None:
        os.makedirs(out_dir, exist_ok=True)
        rundir.atomic_write(os.path.join(out_dir, "mechanism.json"), json.dumps(out, indent=1))
        rundir.atomic_write(os.path.join(out_dir, "mechanism.md"), table(out))
        for name, per_seed in results.items():
            figure(name, per_seed, os.path.join(out_dir, f"mechanism_{name}.png"))
    return out


SCALARS = ("rho", "fisher_share_u", "second_moment_share_u", "fisher_top_overlap_u", "participation_ratio", "snr_u",
           "snr_v", "bias_step", "timing_step", "mean_norm", "sigma_v", "steps")


def _as_json(results: dict, meta: dict) -> dict:
    conds = {}
    for name, per_seed in results.items():
        seeds = [{f: getattr(x, f) for f in SCALARS} | {"fisher_spectrum": x.fisher_spectrum.tolist()} for x in per_seed]
        mean = {f: _mean([getattr(x, f) for x in per_seed]) for f in SCALARS}
        conds[name] = {"mean": mean, "seeds": seeds}
    # NaN (no timing direction) as JSON's null
    return meta | {"conditions": json.loads(json.dumps(conds, default=float), parse_constant=lambda c: None)}


def table(out: dict) -> str:
    lines = [f"Eq. 1's geometry, {out['weights']} readout of {out['run_dir']}"
             f"{' @' + out['variant'] if out['variant'] else ''}; timing direction: "
             f"{out['direction_variant'] or 'none'}; {out['updates']} updates of {out['trials_per_update']} trials "
             "per seed; means over seeds", "",
             "| condition | rho | Fisher share along u | second moment along u | SNR along u | SNR along v | "
             "bias step | timing step | participation ratio |", "|---|---|---|---|---|---|---|---|---|"]
    fmt = lambda v, f="{:.3g}": "n/a" if v is None else f.format(v)
    for name, c in out["conditions"].items():
        m = c["mean"]
        lines.append(f"| {name} | {fmt(m['rho'])} | {fmt(m['fisher_share_u'], '{:.3f}')} | "
                     f"{fmt(m['second_moment_share_u'], '{:.3f}')} | {fmt(m['snr_u'], '{:.2f}')} | "
                     f"{fmt(m['snr_v'], '{:.2f}')} | {fmt(m['bias_step'])} | {fmt(m['timing_step'])} | "
                     f"{fmt(m['participation_ratio'], '{:.1f}')} |")
    return "\n".join(lines) + "\n"


def figure(name: str, per_seed, path: str) -> None:
    """Three panels: F's spectrum per seed (u's share marked), the per-update logit steps along u
    and v, and the accumulated update's signal-to-noise ratio against the updates summed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 3, figsize=(13, 3.8))
    for s, x in enumerate(per_seed):
        line, = ax[0].semilogy(np.arange(1, len(x.fisher_spectrum) + 1), x.fisher_spectrum, lw=1)
        ax[0].axhline(x.fisher_share_u, color=line.get_color(), ls=":", lw=1)
        ax[1].scatter(x.proj_u, x.proj_v, s=6, color=line.get_color(), label=f"seed {s}")
        k = np.arange(1, len(x.proj_u) + 1)
        ax[2].plot(k, np.sqrt(k) * abs(x.snr_u), color=line.get_color(), lw=1)
        ax[2].plot(k, np.sqrt(k) * abs(x.snr_v), color=line.get_color(), lw=1, ls="--")
    ax[0].set(xlabel="eigenvalue rank", ylabel="eigenvalue / tr F", title="empirical Fisher (dotted: share along u)")
    ax[1].axhline(0, color="k", lw=0.5)
    ax[1].axvline(0, color="k", lw=0.5)
    ax[1].set(xlabel="bias logit step (g.u)|m| per unit alpha", ylabel="timing logit step (g.v) sigma_v",
              title="Eq. 1's updates")
    ax[1].legend(fontsize=7)
    ax[2].set(xlabel="updates accumulated", ylabel="|SNR| of the sum", title="solid: along u, dashed: along v")
    rho = _mean([x.rho for x in per_seed])
    fig.suptitle(f"{name}: rho = {rho:.3g} (timing logits per bias logit, mean over seeds)")
    fig.tight_layout()
    tmp = f"{path}.tmp{os.getpid()}.png"
    fig.savefig(tmp, dpi=90)
    plt.close(fig)
    from PIL import Image  # matplotlib's own dependency

    Image.open(tmp).convert("RGB").quantize(colors=64).save(tmp, optimize=True)  # a 64-colour palette: a third of the bytes
    os.replace(tmp, path)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("run_dir")
    ap.add_argument("--conditions", nargs="+", help="the run's conditions to measure (default: all of --variant's)")
    ap.add_argument("--variant", help="the readout variant to measure (conditions <name>@<variant>)")
    ap.add_argument("--direction-variant", help="the variant whose trained change gives the timing direction v")
    ap.add_argument("--trained", action="store_true", help="measure the final readout instead of the initial one")
    ap.add_argument("--updates", type=int, default=32, help="updates recorded per seed (each trials_per_update trials)")
    ap.add_argument("--out", required=True)
    args = ap.parse_args(argv)
    try:
        analyse(args.run_dir, args.conditions, args.variant, args.direction_variant, args.trained, args.updates,
                args.out, compilation_cache=True)
    except ConfigError as e:
        ap.error(str(e))


if __name__ == "__main__":
    main()
