"""A trained agent as one file, and back.

    python -m airhockey_jax.analysis.export RUN_DIR --condition NAME --seed I [--out FILE]
    python -m airhockey_jax.analysis.export FILE --check          # replay its evaluation episodes
    python -m airhockey_jax.analysis.export FILE --nir OUT.nir    # the network in NIR, and its LIF agreement

The agent file (`.npz`, arrays only, no pickles) holds everything one agent's decisions depend
on: the run's config (JSON), the condition's name and parameters (puck start distribution,
encoder ranges, learning rule), the lane's reservoir (input synapses and per-neuron mismatch),
its readout weights, the run's evaluation key and the run's own evaluation of that lane.
`load` rebuilds the agent; `evaluate` replays the run's evaluation episodes of that lane (the
runner's `evaluate_agents`: the sweep's episodes from its keys), so a loaded agent reproduces
them exactly (same machine).
`condition`/`seed` default to the run's first.

`to_nir` writes the network in NIR (the neuromorphic intermediate representation,
`pip install -e '.[nir]'`): input (60 generators) -> input synapses (Linear) -> reservoir
(CubaLIF, its nearest LIF form; the AdEx terms it drops in the node's metadata) -> the readout's
spike filter (LI) -> readout (Linear, the trained weights exactly) -> output (2 logits of the
softmax policy). `lif_agreement` runs the CubaLIF reading of the graph beside the AdEx reservoir
on the same spike trains and reports how closely their window counts agree.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os

import jax
import jax.numpy as jnp
import numpy as np

from airhockey_jax.analysis.saved import lane_of, load_run, read_run
from airhockey_jax.config import ConfigError, to_dict
from airhockey_jax.running import rundir

FORMAT = "airhockey_jax.agent/2"  # /2: the input synapses as multiplicities and per-neuron weights
EVALUATION_FIELDS = ("success", "ret", "length")


@dataclasses.dataclass(frozen=True)
class ExportedAgent:
    """One trained agent: the run it came from and its lane's learned and fixed parameters."""

    run: object  # config.RunConfig of the run (all its conditions; the agent's is `condition_name`)
    condition_name: str
    seed_index: int  # 0 .. n_seeds - 1 within the run; the reservoir seed is fold_in(run.seed, seed_index)
    weights: jnp.ndarray  # (N, 2) readout
    reservoir: object  # reservoir.ReservoirParams
    condition: object  # train.Condition
    eval_key: jnp.ndarray  # the run's evaluation key (typed key)
    evaluation: dict  # the run's evaluation of this lane: success, ret, length per episode



def _named_leaves(tree, prefix: str) -> dict:
    """{prefix + path: array} of a pytree's leaves."""
    leaves, _ = jax.tree_util.tree_flatten_with_path(tree)
    return {prefix + jax.tree_util.keystr(p): np.asarray(v) for p, v in leaves}


def _fill(template, arrays: dict, prefix: str, path: str):
    """The pytree `template` with each leaf read from `arrays` under its name."""
    leaves, treedef = jax.tree_util.tree_flatten_with_path(template)
    out = []
    for p, leaf in leaves:
        name = prefix + jax.tree_util.keystr(p)
        if name not in arrays:
            raise ConfigError(f"{path}: no array {name!r}: not an agent file of this version")
        value = arrays[name]
        if value.shape != np.shape(leaf):
            raise ConfigError(f"{path}: {name} has shape {value.shape}, the config gives {np.shape(leaf)}")
        out.append(jnp.asarray(value))
    return jax.tree_util.tree_unflatten(treedef, out)


def export_agent(run_dir: str, out: str | None = None, condition: str | None = None, seed: int | None = None,
                 compilation_cache: bool = False) -> str:
    """Write one agent of the finished run in run_dir (default file: RUN_DIR/agents/<condition>_seed<i>.npz);
    returns the path. The file is written atomically."""
    if out is not None:
        rundir.check_output(out, directory=False)
    run = read_run(run_dir)
    lane, name, seed = lane_of(run, condition, seed)  # before anything loads or compiles
    run, runner, _, state, _ = load_run(run_dir, compilation_cache, run)
    pick = lambda tree: jax.tree.map(lambda x: x[lane], tree)
    state, (summ, _) = runner.evaluate(state)
    arrays = {"format": np.array(FORMAT), "config_json": np.array(json.dumps(to_dict(run))),
              "condition_name": np.array(name), "seed_index": np.array(seed, np.int64),
              "eval_key": np.asarray(jax.random.key_data(runner.eval_key)), "weights": np.asarray(pick(state.weights))}
    arrays.update(_named_leaves(pick(state.reservoir), "reservoir"))
    arrays.update(_named_leaves(pick(runner.conditions), "condition"))
    arrays.update({f"evaluation.{k}": np.asarray(pick(summ[k])) for k in EVALUATION_FIELDS})
    out = out or os.path.join(run_dir, "agents", f"{name}_seed{seed}.npz")
    os.makedirs(os.path.dirname(os.path.abspath(out)), exist_ok=True)
    tmp = f"{out}.tmp{os.getpid()}.npz"
    np.savez(tmp, **arrays)
    os.replace(tmp, out)
    return out


def load(path: str) -> ExportedAgent:
    """The agent of an agent file, its pytrees rebuilt against the shapes its config gives."""
    from airhockey_jax.running.experiment import build_run_config
    from airhockey_jax.train import conditions_pytree, make_train

    if not os.path.isfile(path):
        raise ConfigError(f"{path}: no such agent file")
    try:
        with np.load(path, allow_pickle=False) as f:
            arrays = {k: f[k] for k in f.files}
    except (OSError, ValueError):
        raise ConfigError(f"{path}: not an agent file (an .npz of arrays that `export` writes)") from None
    if str(arrays.get("format", "")) != FORMAT:
        raise ConfigError(f"{path}: not an agent file of format {FORMAT} (an earlier format's agent: export it "
                          "again from its run directory)")
    run = build_run_config(json.loads(str(arrays["config_json"])))
    name, seed = str(arrays["condition_name"]), int(arrays["seed_index"])
    lane, _, _ = lane_of(run, name, seed)
    c = lane // run.n_seeds
    cond_template = jax.tree.map(lambda x: x[c], conditions_pytree(run))
    fns = make_train(run.train_config())
    state_shape = jax.eval_shape(fns.init, jax.random.key(0), cond_template)
    return ExportedAgent(
        run=run, condition_name=name, seed_index=seed, weights=jnp.asarray(arrays["weights"]),
        reservoir=_fill(state_shape.reservoir, arrays, "reservoir", path),
        condition=_fill(cond_template, arrays, "condition", path),
        eval_key=jax.random.wrap_key_data(jnp.asarray(arrays["eval_key"])),
        evaluation={k: arrays[f"evaluation.{k}"] for k in EVALUATION_FIELDS})


def evaluate(agent: ExportedAgent):
    """The run's evaluation episodes of this agent, replayed by `Runner.evaluate_agents` (one lane):
    (summary {success, ret, length} per episode, per-step trajectory (episodes, steps, ...):
    obs, qpos_arm, pi, p_forward, action, filtered, reward, valid, ...), host arrays."""
    from airhockey_jax.running.runner import Runner

    runner = Runner(agent.run)
    one = lambda tree: jax.tree.map(lambda x: jnp.asarray(x)[None], tree)
    summ, traj = runner.evaluate_agents(one(agent.weights), one(agent.reservoir), one(agent.condition), agent.eval_key)
    return ({k: np.asarray(summ[k])[0] for k in EVALUATION_FIELDS}, jax.tree.map(lambda x: np.asarray(x)[0], traj))


def to_nir(agent: ExportedAgent):
    """The agent's network as a `nir.NIRGraph`. Times in seconds; the reservoir's state is its
    current-mode membrane current (pA), so v_threshold is the AdEx threshold current.

    The CubaLIF reads the module docstring of `reservoir` with the AHP adaptation, the positive
    feedback, the refractory period and the rectifications left out:
        tau_syn dI/dt = -I + W S,  tau_mem dv/dt = -v + g I,  spike and reset to v_reset at v >= v_threshold,
    with W = w_in tau_syn (a jump of w_in pA per input spike, as the DPI synapse's). The readout's
    filter s <- exp(-1 / F) s + counts per control step is an LI with tau = F control_dt and r = tau
    (each spike adds 1), sampled at the end of each control window."""
    try:
        import nir
    except ImportError:
        raise ConfigError("the NIR export needs nir: pip install -e '.[nir]'") from None
    run, p = agent.run, jax.tree.map(np.asarray, agent.reservoir)
    rcfg, ocfg = run.agent.reservoir, run.agent.readout
    if rcfg.model != "adex":
        raise ConfigError(f"the NIR export writes the AdEx reservoir; this agent's reservoir.model is {rcfg.model!r}")
    n, n_in = p.w_in_pA.shape
    tau_syn_s, tau_mem_s = p.tau_syn_ms * 1e-3, p.tau_mem_ms * 1e-3
    dropped = {"tau_ahp_s": p.tau_ahp_ms * 1e-3, "ahp_jump_pA": rcfg.ahp_jump_pA, "feedback_gain": rcfg.feedback_gain,
               "feedback_threshold_pA": rcfg.feedback_threshold_pA, "feedback_norm_pA": rcfg.feedback_norm_pA,
               "refractory_s": p.refractory_ms * 1e-3, "dc_pA": rcfg.dc_pA, "noise_pA_per_step": rcfg.noise_pA,
               "dt_s": rcfg.dt_ms * 1e-3, "model": "DYNAP-SE AdEx (airhockey_jax.agent.reservoir.neuron_step)"}
    filter_tau_s = np.full(n, ocfg.filter_frames * run.env.control_dt_s, np.float32)
    nodes = {
        "input": nir.Input(input_type={"input": np.array([n_in])},
                           metadata={"encoder": "6 variables x n Gaussian-tuned regular spike generators"}),
        "input_synapses": nir.Linear(weight=(p.w_in_pA * tau_syn_s[:, None]).astype(np.float32)),
        "reservoir": nir.CubaLIF(tau_syn=tau_syn_s.astype(np.float32), tau_mem=tau_mem_s.astype(np.float32),
                                 r=p.gain_ratio.astype(np.float32), v_leak=np.zeros(n, np.float32),
                                 v_threshold=p.threshold_pA.astype(np.float32),
                                 v_reset=np.full(n, rcfg.reset_pA, np.float32), metadata=dropped),
        "spike_filter": nir.LI(tau=filter_tau_s, r=filter_tau_s, v_leak=np.zeros(n, np.float32),
                               metadata={"sampled_every_s": run.env.control_dt_s}),
        "readout": nir.Linear(weight=np.asarray(agent.weights).T.copy()),
        "output": nir.Output(output_type={"output": np.array([2])},
                             metadata={"policy": "softmax over the 2 logits, one action per control step: home, forward"}),
    }
    edges = [("input", "input_synapses"), ("input_synapses", "reservoir"), ("reservoir", "spike_filter"),
             ("spike_filter", "readout"), ("readout", "output")]
    return nir.NIRGraph(nodes=nodes, edges=edges, metadata={"condition": agent.condition_name,
                                                             "seed_index": agent.seed_index})


def lif_window_counts(graph, in_spikes: np.ndarray, dt_s: float) -> np.ndarray:
    """Spike counts (windows, N) of the graph's CubaLIF reservoir on input spike counts
    (windows, steps, inputs), integrated as the AdEx reservoir is (exact synaptic decay, forward
    Euler membrane, float32), from rest; state carries over from window to window."""
    w = np.asarray(graph.nodes["input_synapses"].weight, np.float32)
    lif = graph.nodes["reservoir"]
    tau_syn, tau_mem = np.asarray(lif.tau_syn, np.float32), np.asarray(lif.tau_mem, np.float32)
    r, v_th, v_reset = (np.asarray(x, np.float32) for x in (lif.r, lif.v_threshold, lif.v_reset))
    decay = np.exp(-np.float32(dt_s) / tau_syn)
    jump = w / tau_syn[:, None]  # W S / tau_syn: the synaptic jump per input spike
    i_syn, v = np.zeros(len(tau_syn), np.float32), v_reset.copy()
    counts = np.zeros((in_spikes.shape[0], len(tau_syn)), np.float32)
    for k, window in enumerate(np.asarray(in_spikes, np.float32)):
        for s in window:
            i_syn = i_syn * decay + jump @ s
            v = v + np.float32(dt_s) / tau_mem * (-v + r * i_syn)
            spikes = v >= v_th
            v = np.where(spikes, v_reset, v)
            counts[k] += spikes
    return counts


def lif_agreement(agent: ExportedAgent, graph, observations: np.ndarray) -> dict:
    """The CubaLIF graph beside the AdEx reservoir (noise off) on the encoder's spike trains of
    `observations` (windows, 6), both from rest: window-count statistics over neurons and windows."""
    from airhockey_jax.agent import encoder as enc
    from airhockey_jax.agent import reservoir as res

    rcfg = agent.run.agent.reservoir
    dt_s = rcfg.dt_ms * 1e-3
    steps = rcfg.window_steps(agent.run.env.control_dt_s)
    ecfg = agent.run.agent.encoder
    spikes = np.stack([np.asarray(enc.encode(jnp.asarray(o), agent.condition.encoder, ecfg, steps, dt_s))
                       for o in observations])
    quiet = dataclasses.replace(rcfg, noise_pA=0.0)
    max_active = enc.max_active_inputs(ecfg, steps, dt_s)
    window = lambda state, s: res.run_window(state, s, agent.reservoir, quiet, None, max_active)
    _, adex = jax.lax.scan(window, res.init_state(quiet), jnp.asarray(spikes))
    adex, lif = np.asarray(adex), lif_window_counts(graph, spikes, dt_s)
    corr = np.corrcoef(adex.ravel(), lif.ravel())[0, 1] if adex.std() > 0 and lif.std() > 0 else float("nan")
    return {"windows": int(adex.shape[0]), "neurons": int(adex.shape[1]),
            "equal_counts": float((adex == lif).mean()), "count_correlation": float(corr),
            "mean_count_adex": float(adex.mean()), "mean_count_lif": float(lif.mean())}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("path", help="a finished sweep's output directory, or an agent file with --check")
    ap.add_argument("--condition", help="the agent's condition (default: the run's first)")
    ap.add_argument("--seed", type=int, help="the agent's seed index in the run (default 0)")
    ap.add_argument("--out", help="the agent file (default RUN_DIR/agents/<condition>_seed<i>.npz)")
    ap.add_argument("--check", action="store_true", help="load an agent file and replay its evaluation episodes")
    ap.add_argument("--nir", help="write the agent file's network in NIR here and report the LIF form's agreement")
    args = ap.parse_args(argv)
    try:
        if args.nir:
            import nir

            agent = load(args.path)
            graph = to_nir(agent)
            nir.write(args.nir, graph)
            _, traj = evaluate(agent)
            obs = traj["obs"][0][traj["valid"][0]]
            stats = lif_agreement(agent, nir.read(args.nir), obs)
            print(f"wrote {args.nir}; the LIF form beside the AdEx reservoir on evaluation episode 0 "
                  f"({stats['windows']} windows x {stats['neurons']} neurons): equal window counts "
                  f"{100 * stats['equal_counts']:.1f} %, count correlation {stats['count_correlation']:.3f}, "
                  f"mean count {stats['mean_count_adex']:.2f} (AdEx) vs {stats['mean_count_lif']:.2f} (LIF)")
            return
        if args.check:
            agent = load(args.path)
            got, _ = evaluate(agent)
            same = all(np.array_equal(got[k], agent.evaluation[k]) for k in EVALUATION_FIELDS)
            print(f"{args.path}: {agent.condition_name}, seed {agent.seed_index}: success "
                  f"{got['success'].mean():.3f} over {got['success'].size} evaluation episodes; "
                  f"{'identical to' if same else 'DIFFERENT from'} the run's own evaluation")
            raise SystemExit(0 if same else 1)
        print(f"wrote {export_agent(args.path, args.out, args.condition, args.seed, compilation_cache=True)}")
    except ConfigError as e:
        ap.error(str(e))


if __name__ == "__main__":
    main()
