"""Benchmarks (figures, not tests): `python -m airhockey_jax.benchmarks {env,agent,levers,kernels,scaling,compile}`.

env    : environment control steps per second (each 20 physics substeps with primitives, IK and
         the joint controller) of the MJX env at several lane counts, side by side with the same
         MJCF stepped by plain MuJoCo: `mujoco.rollout` on every core (physics only, open-loop
         torques: an upper bound for plain MuJoCo) and a plain Python loop with the same
         controller written in NumPy (`numpy_baseline`).
agent  : full-agent control steps per second (encoder, 20 ms reservoir, readout, e-prop,
         20 physics substeps) of the trainer at several lane counts, its compile time, and the
         extrapolated wall time of the whole paper (8 conditions x 10 seeds x 2000 episodes),
         beside the NumPy agent on every CPU core (`numpy_baseline`).
         `--set env.table.solver_iterations=1` (repeatable) overrides any env/agent config key.
levers : the speed levers of `experiments/benchmarks/levers.md`, each an `agent` run in its own
         process (so XLA flags can differ) at one lane count, as ratios to the first variant.
kernels: the kernels (top-level instructions: fusions, library calls, copies) of one compiled
         physics substep per `levers` variant, on this backend: what a latency-bound substep costs.
scaling: the sweep's sharded program on 1, 2, 4, ... visible devices at a fixed number of lanes
         per device: steps/s per device and the efficiency against one device.
compile: a run's start-up (`--experiment NAME`, default smoke; `--set` any sweep key): each of its
         programs traced, lowered and compiled by XLA in turn without the persistent cache, with
         jaxpr and HLO sizes, and the per-lane equations of the env step, physics and decision.
Each prints a table last; `--json PATH` also writes the figures with the record's date, commit
and device (`record`).

Modules: `record` (what a record names), `workload` (the benchmarks' run and launch, the
config overrides), `throughput` (env, agent, scaling), `numpy_baseline` (the agent and the
controller without JAX), `levers` (the lever table, kernel counts), `compile` (start-up by program and stage), `__main__` (the CLI).
"""
