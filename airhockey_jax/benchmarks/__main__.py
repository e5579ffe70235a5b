"""The benchmarks' command line: `python -m airhockey_jax.benchmarks MODE` (modes: the package's
docstring)."""

from __future__ import annotations

import argparse
import json

import jax

from airhockey_jax import benchmarks
from airhockey_jax.benchmarks.compile import PIECES, PROGRAMS, bench_compile
from airhockey_jax.benchmarks.levers import LEVER_BASE, LEVERS, bench_levers, substep_kernels
from airhockey_jax.benchmarks.numpy_baseline import bench_numpy_agent, bench_python_loop
from airhockey_jax.benchmarks.record import meta as _meta
from airhockey_jax.benchmarks.record import write_json as _write_json
from airhockey_jax.benchmarks.throughput import bench_agent, bench_mjx_env, bench_mujoco_rollout, bench_scaling
from airhockey_jax.benchmarks.workload import PAPER_LANES, TRIALS, apply_overrides, paper_estimate_s
from airhockey_jax.config import ConfigError, RunConfig
from airhockey_jax.running.runner import quiet_libraries, use_cpu_devices, use_partitioner


def _main_kernels(args):
    lanes = (args.lanes or [PAPER_LANES])[0]
    rows = []
    for i, (name, overrides, _) in enumerate(LEVERS):
        env_overrides = [o for o in LEVER_BASE + list(overrides) if o.startswith("env.")]
        if (args.only and i not in args.only) or (not args.only and any(r["overrides"] == env_overrides for r in rows)):
            continue
        cfg = apply_overrides(env_overrides)[0]
        rows.append({"variant": name, "overrides": env_overrides, **substep_kernels(cfg, lanes)})
        print(json.dumps(rows[-1]), flush=True)
    meta = _meta(args)
    print(f"\n# kernels per physics substep at {lanes} lanes on {meta['device']}, commit {meta['commit']}, "
          f"{meta['date']}, jax {meta['jax']} (env settings of each lever; XLA flags not applied)")
    print("| variant | substep kernels | of which the physics step (mjx.step or planar.step) |")
    print("|---|---|---|")
    for r in rows:
        print(f"| {r['variant']} | {r['substep_kernels']} | {r['mjx_step_kernels']} |")
    _write_json(args.json, meta, rows)


def _main_compile(args):
    from airhockey_jax.running.experiment import build_run_config, compose

    try:
        run = build_run_config(compose([f"+experiment={args.experiment}", "compilation_cache_dir=null",
                                        f"cpu_devices={args.cpu_devices}", *args.set])[0])
    except ConfigError as e:
        raise SystemExit(f"configuration error: {e}")
    rows, pieces = bench_compile(run, args.programs)
    meta = _meta(args)
    meta.update(experiment=args.experiment, lanes=len(run.conditions) * run.n_seeds, **pieces)
    print(f"\n# start-up of +experiment={args.experiment} ({meta['lanes']} lanes, {run.agent.reservoir.n_neurons} neurons), "
          f"each program in turn, no persistent cache, on {meta['device']}, commit {meta['commit']}, {meta['date']}, "
          f"jax {meta['jax']}")
    print("| program | trace s | lower s | XLA s | total s | jaxpr equations | HLO instructions |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['program']} | {r['trace_s']:.2f} | {r['lower_s']:.2f} | {r['xla_s']:.2f} | {r['total_s']:.2f} | "
              f"{r['jaxpr_eqns']} | {r['hlo_instructions']} |")
    print(f"building the runner (model, backend): {pieces['build_s']:.2f} s; per lane: env step {pieces['env_step_eqns']} "
          f"equations, of which physics {pieces['physics_eqns']}; agent decision {pieces['agent_act_eqns']}")
    _write_json(args.json, meta, rows)


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m airhockey_jax.benchmarks", description=benchmarks.__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("mode", choices=["env", "agent", "levers", "kernels", "scaling", "compile"])
    ap.add_argument("--experiment", default="smoke", help="compile mode: the run whose programs are timed")
    ap.add_argument("--lanes", type=int, nargs="+", default=None)
    ap.add_argument("--steps", type=int, default=50, help="control steps per lane (env mode)")
    ap.add_argument("--updates", type=int, default=3, help="updates timed (agent mode)")
    ap.add_argument("--neurons", type=int, default=1020)
    ap.add_argument("--baselines", action=argparse.BooleanOptionalAction, default=True)
    ap.add_argument("--json", default=None)
    ap.add_argument("--programs", nargs="+", default=["init_lane", "train_chunk"],
                    choices=PROGRAMS + PIECES,
                    help="compile mode: the sweep's programs (init_lane, train_chunk) and pieces jitted alone over "
                         "the run's lanes (env_step, physics, agent_act) to compile, in turn")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="env/agent config override, or a run-level key (workload.RUN_KEYS)")
    ap.add_argument("--only", type=int, nargs="+", default=None, help="levers/kernels mode: variant indices to run")
    ap.add_argument("--lanes-per-device", type=int, default=160, help="scaling mode: trial lanes per device")
    ap.add_argument("--cpu-devices", type=int, default=RunConfig.cpu_devices,
                    help="host devices the CPU is split into, as the sweep's cpu_devices (default %(default)s)")
    args = ap.parse_args(argv)
    if args.cpu_devices < 1:
        ap.error("--cpu-devices must be >= 1")
    use_cpu_devices(args.cpu_devices)  # before anything starts JAX's backend
    quiet_libraries()
    use_partitioner(RunConfig())  # the sweep's partitioner on a CPU split into host devices
    if args.mode == "compile":  # the sweep's own overrides (any key), not the workload's
        return _main_compile(args)
    try:
        env_cfg = apply_overrides(args.set)[0]  # bad keys fail here, before any compile
    except ConfigError as e:
        ap.error(str(e))
    if args.mode == "levers":
        return _main_levers(args)
    if args.mode == "kernels":
        return _main_kernels(args)
    if args.mode == "scaling":
        return _main_scaling(args)
    gpu = jax.devices()[0].platform == "gpu"
    lanes = args.lanes or ([1, 160, 1024, 8192] if gpu else ([1, 16, 256] if args.mode == "env" else [2, 16, 160]))
    if any(n < 1 for n in lanes):
        ap.error("--lanes must be positive")
    if args.mode == "agent":  # an agent lane is one trial; a seed runs its update's 2 trials side by side
        lanes = [max(n // TRIALS, 1) * TRIALS for n in lanes]
    meta = _meta(args, mjx_impl=env_cfg.resolve(jax.default_backend()).mjx_impl)  # the physics these rows ran
    if args.mode == "agent" and args.baselines:
        # Lanes are independent and the baseline is CPU-bound, so its throughput does not
        # depend on the lane count once every core is busy: one measurement serves every row.
        # It runs first, so every row printed carries its ratio (a run cut short keeps them).
        base, nproc = bench_numpy_agent(args.neurons)
        meta["numpy_agent_steps_per_s"], meta["numpy_agent_processes"] = base, nproc
        print(json.dumps({"numpy_agent_steps_per_s": base, "numpy_agent_processes": nproc}), flush=True)
    rows = []
    for n in lanes:
        row = {"lanes": n}
        if args.mode == "env":
            row["mjx_steps_per_s"], row["compile_s"] = bench_mjx_env(n, args.steps, env_cfg)  # with the --set env keys
            if args.baselines:
                row["mujoco_rollout_steps_per_s"] = bench_mujoco_rollout(n, args.steps, env_cfg)
                row["python_loop_steps_per_s"], row["python_loop_capped"] = bench_python_loop(n, args.steps, env_cfg)
        else:
            row["agent_steps_per_s"], row["compile_s"], row["s_per_update"], row["first_call_s"], row["lower_s"] = bench_agent(
                n, args.updates, args.neurons, args.set)
            if args.baselines:  # fewer lanes than cores keep only that many cores busy
                row["numpy_agent_steps_per_s"] = base * min(n, nproc) / nproc
                row["ratio"] = row["agent_steps_per_s"] / row["numpy_agent_steps_per_s"]
        rows.append(row)
        print(json.dumps(row), flush=True)
    if args.mode == "agent":
        at160 = [r for r in rows if r["lanes"] == PAPER_LANES]
        if at160:
            meta["paper_estimate_s"] = paper_estimate_s(at160[0])
    print(f"\n# {args.mode} benchmark on {meta['device']}, physics {meta['mjx_impl']}, commit {meta['commit']}, {meta['date']}, "
          f"jax {meta['jax']}")
    cols = [k for k in rows[0] if k != "lanes"]
    print("| lanes | " + " | ".join(cols) + " |")
    print("|---" * (len(cols) + 1) + "|")
    for r in rows:
        print(f"| {r['lanes']} | " + " | ".join(f"{r[c]:.4g}" if isinstance(r[c], float) else str(r[c]) for c in cols) + " |")
    if args.mode == "env" and args.baselines:
        for r in rows:
            print(f"lanes {r['lanes']}: MJX / rollout = {r['mjx_steps_per_s'] / r['mujoco_rollout_steps_per_s']:.3g}, "
                  f"MJX / python loop = {r['mjx_steps_per_s'] / r['python_loop_steps_per_s']:.3g}")
    if "paper_estimate_s" in meta:
        print(f"whole paper (160 lanes x 1000 updates) estimated: {meta['paper_estimate_s']:.0f} s including compile")
    _write_json(args.json, meta, rows)


def _main_scaling(args):
    if args.lanes_per_device < 2:
        raise SystemExit("--lanes-per-device must be >= 2 (one seed runs 2 trial lanes)")
    rows = bench_scaling(args.lanes_per_device, args.updates, args.neurons, args.set)
    meta = _meta(args)
    meta["visible_devices"] = jax.device_count()
    print(f"\n# scaling over devices, {args.lanes_per_device} lanes per device, {args.neurons} neurons, on "
          f"{jax.device_count()} x {meta['device']}, commit {meta['commit']}, {meta['date']}, jax {meta['jax']}")
    print("| devices | lanes | agent steps/s | per device | efficiency vs 1 device | s per update | compile s |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['devices']} | {r['lanes']} | {r['agent_steps_per_s']:.4g} | {r['agent_steps_per_s_per_device']:.4g} | "
              f"{r['efficiency']:.3f} | {r['s_per_update']:.4g} | {r['compile_s']:.3g} |")
    _write_json(args.json, meta, rows)


def _main_levers(args):
    lanes = (args.lanes or [PAPER_LANES])[0]
    rows = bench_levers(lanes, args.updates, args.neurons, args.only)
    meta = _meta(args)
    base = next((r for r in rows if "s_per_update" in r), None)
    print(f"\n# speed levers at {lanes} lanes, {args.neurons} neurons, on {meta['device']}, commit {meta['commit']}, "
          f"{meta['date']}, jax {meta['jax']}")
    print("| variant | s per update | speed-up vs first | compile s | of which lowering s | whole paper est. s |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        if "s_per_update" not in r:
            print(f"| {r['variant']} | failed: {r['error']} | | | | |")
            continue
        print(f"| {r['variant']} | {r['s_per_update']:.4g} | {base['s_per_update'] / r['s_per_update']:.3g} | "
              f"{r['compile_s']:.3g} | {r['lower_s']:.3g} | {paper_estimate_s(r):.0f} |")
    _write_json(args.json, meta, rows)


if __name__ == "__main__":
    main()
