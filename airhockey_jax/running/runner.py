"""The lanes of a run and their compiled programs: conditions x reservoir seeds flattened into
one lane axis (lane c * n_seeds + s), vmapped once and, with several devices, sharded over a
1-D mesh; and the memory a run's lanes need, checked before anything compiles."""

from __future__ import annotations

import functools
import logging
import os
from typing import Callable, NamedTuple

import chex
import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding
from jax.sharding import PartitionSpec as P

from airhockey_jax.config import ConfigError, RunConfig, TrainConfig
from airhockey_jax.task.env import Transition
from airhockey_jax.train import Decision, EvalSteps, TrainFns, conditions_pytree, make_train


@chex.dataclass
class ReplaySteps(EvalSteps):
    """And what a replay of one agent draws or checks: the table, the arm, the policy and the
    reservoir's filtered counts."""

    obs: jnp.ndarray
    qpos_arm: jnp.ndarray
    pi: jnp.ndarray
    filtered: jnp.ndarray
    reward: jnp.ndarray

    @classmethod
    def of(cls, tr: Transition, d: Decision) -> "ReplaySteps":
        return cls(**EvalSteps.of(tr, d), obs=tr.obs, qpos_arm=tr.qpos_arm, pi=d.pi, filtered=d.filtered, reward=tr.reward)


class PhysicsError(RuntimeError):
    """The simulation produced non-finite values."""


class LearningError(RuntimeError):
    """The learned state (readout weights) became non-finite."""


def seed_keys(run: RunConfig):
    """The run's seed keys fold_in(key(run.seed), s), s = 0 .. n_seeds - 1: one program."""
    return _seed_keys(run.seed, run.n_seeds)


@functools.partial(jax.jit, static_argnums=(0, 1))
def _seed_keys(seed: int, n_seeds: int):
    return jax.vmap(lambda s: jax.random.fold_in(jax.random.key(seed), s))(jnp.arange(n_seeds))


@functools.partial(jax.jit, static_argnums=0)
def _eval_key(seed: int):
    """The evaluation episodes' key of a run with this seed (`Runner.eval_key`)."""
    return jax.random.fold_in(jax.random.key(seed), 10_000_019)


@functools.partial(jax.jit, static_argnums=1)
def _lane_episodes(ev, n: int):
    """`Evaluation.episodes(n)` of every lane, as one program (eagerly, each leaf's reshape and
    slice would compile its own)."""
    return jax.vmap(lambda e: e.episodes(n))(ev)


def lane_axis(run: RunConfig, per_condition):
    """Conditions x seeds flattened into one lane axis, lane c * n_seeds + s: (the seeds' key data
    (C S, ...), `per_condition` (a pytree of (C, ...) arrays) repeated per seed). A program vmapped
    once over the lanes has its loops' bodies batched once; under nested vmaps (conditions, then
    seeds) JAX batches every loop body again at each level, which only lengthens the tracing.
    Host (NumPy) arrays: copying values needs no compiled program."""
    C, S = len(run.conditions), run.n_seeds
    return (np.tile(np.asarray(jax.random.key_data(seed_keys(run))), (C, 1)),
            jax.tree.map(lambda x: np.repeat(np.asarray(x), S, axis=0), per_condition))


class Programs(NamedTuple):
    """A run's jitted programs over the lane axis (see `Runner`)."""

    fns: TrainFns
    lanes: NamedSharding  # the lane axis over the devices' 1-D mesh
    init: Callable  # (key data (L, ...), conditions) -> TrainState (L lanes)
    chunk: Callable  # (state, conditions, key, evaluating) -> (state, metrics, Evaluation); donates the state
    evaluate_agents: Callable  # (weights, reservoir, conditions, key) -> (summaries, ReplaySteps)
    weights_finite: Callable  # state -> (L,) bool


@functools.lru_cache(maxsize=1)
def host_vector_width() -> int | None:
    """512 where the host CPU has AVX-512 (`avx512f` among /proc/cpuinfo's flags), else None
    (XLA's default preferred width, 256 bits)."""
    try:
        with open("/proc/cpuinfo") as f:
            flags = next((line.split(":", 1)[1].split() for line in f if line.startswith("flags")), [])
    except OSError:
        return None
    return 512 if "avx512f" in flags else None


def compiler_options(run: RunConfig, platform: str) -> tuple:
    """XLA options of the sweep's programs on `platform`, as (name, value) pairs: on the CPU,
    `run.xla_cpu_fusion_emitters` (XLA's own default is on), the preferred vector width
    (`run.xla_cpu_vector_width`, 0: `host_vector_width`) and LLVM's optimisation level
    (`run.xla_cpu_optimization_level`, 0: XLA's own)."""
    if platform != "cpu":
        return ()
    width = run.xla_cpu_vector_width or host_vector_width()
    level = run.xla_cpu_optimization_level
    return ((("xla_cpu_use_fusion_emitters", run.xla_cpu_fusion_emitters),)
            + ((("xla_cpu_prefer_vector_width", width),) if width else ())
            + ((("xla_backend_optimization_level", level),) if level else ()))


@functools.lru_cache(maxsize=8)
def _programs(cfg: TrainConfig, updates_per_chunk: int, eval_episodes: int, devices: tuple,
              options: tuple = ()) -> Programs:
    """The jitted programs of every run with this trainer config, chunk length, evaluation size,
    devices and XLA options (`compiler_options`): the values that fix the programs (seeds,
    conditions and rule values are arguments). Runs that share them in one process share the
    traced programs as well as XLA's compiled ones (JAX's persistent cache keeps only the latter)."""
    fns = make_train(cfg)
    jit = functools.partial(jax.jit, compiler_options=dict(options) or None)
    mesh = Mesh(np.array(devices), ("lanes",))
    lanes = NamedSharding(mesh, P("lanes"))

    # the programs are named functions, so JAX's compile logs and profiles name them
    def init_lane(key_data, cond):
        return fns.init(jax.random.wrap_key_data(key_data), cond)

    # training and evaluation are the two modes of one program (`TrainFns.chunk`): the control
    # step is traced, batched and compiled once
    def train_chunk(state, cond, key, evaluating):
        return fns.chunk_lanes(state, cond, updates_per_chunk, eval_episodes, key, evaluating)

    # several devices: a shard_map, so each device runs the loop over its own lanes with no
    # collective inside it (the lanes are independent; under plain jit the auto-reset
    # while_loop's predicate and its per-lane metric writes would be cross-device operations
    # at every control step). One device: the lanes' program itself.
    chunk = train_chunk  # the lanes' one loop (`TrainFns.chunk_lanes`)
    if len(devices) > 1:
        chunk = jax.shard_map(chunk, mesh=mesh, in_specs=(P("lanes"), P("lanes"), P(), P()), out_specs=P("lanes"),
                              check_vma=False)

    def evaluate_agents(weights, reservoir, cond, key):
        """Lanes given as (weights, reservoir, condition): their `eval_episodes` episodes by `episode`,
        with every per-step field a replay draws (`ReplaySteps`); the same episodes as the chunk's
        evaluation. One vmap over lanes x episodes (each lane's agent repeated per episode): a
        single batching level traces in about 40 % of the time of nested vmaps."""
        n = weights.shape[0]
        keys = jnp.tile(jax.random.split(key, eval_episodes), (n,))
        rep = lambda tree: jax.tree.map(lambda x: jnp.repeat(x, eval_episodes, axis=0), tree)
        summ, _, (tr, d) = jax.vmap(fns.episode)(rep(weights), rep(reservoir), rep(cond), keys)
        return jax.tree.map(lambda x: x.reshape(n, eval_episodes, *x.shape[1:]), (summ, ReplaySteps.of(tr, d)))

    def weights_finite(state):
        return jnp.isfinite(state.weights).all(axis=(-2, -1))

    # the state is placed as the chunk returns it, so the second chunk reuses the first's program
    return Programs(fns=fns, lanes=lanes, init=jit(jax.vmap(init_lane), out_shardings=lanes),
                    chunk=jit(chunk, donate_argnums=0),
                    evaluate_agents=jit(evaluate_agents), weights_finite=jit(weights_finite))


class Runner:
    """The compiled, lane-batched pieces of one run.

    Lanes are conditions x seeds flattened (lane c * n_seeds + s) and vmapped once; with several
    devices the lane axis is sharded over a 1-D mesh (`NamedSharding`) and the training chunk is
    a `shard_map` over it, so each device runs its share of the lanes independently.
    On one device the chunk is the plain vmapped program.
    """

    def __init__(self, run: RunConfig):
        self.run = run
        C, S = len(run.conditions), run.n_seeds
        self.n_lanes = C * S
        if run.n_devices > len(jax.devices()):
            raise ConfigError(f"n_devices={run.n_devices} but only {len(jax.devices())} device(s) are visible")
        devices = jax.devices()[: mesh_size(run, len(jax.devices()))]
        if self.n_lanes % len(devices):
            raise ConfigError(f"{C} condition(s) x {S} seed(s) = {self.n_lanes} lanes do not divide over "
                              f"{len(devices)} devices; change n_seeds or n_devices (0: the most devices the lanes divide over)")
        self.updates_per_chunk = run.chunk_episodes // run.agent.readout.trials_per_update
        programs = _programs(run.train_config(), self.updates_per_chunk, run.eval_episodes, tuple(devices),
                             compiler_options(run, devices[0].platform))
        self.mesh = programs.lanes.mesh
        place = lambda tree: jax.device_put(tree, programs.lanes)
        keys, conds = lane_axis(run, conditions_pytree(run))
        self.conditions, self.keys = place(conds), place(keys)
        self.fns, self.init, self.chunk = programs.fns, programs.init, programs.chunk
        self.evaluate_agents = programs.evaluate_agents
        self.weights_finite = programs.weights_finite
        # any subset of lanes (state and conditions picked alike) gets the same evaluation keys; the
        # key is an argument, not a constant, so runs that differ only in seed share the program
        self.eval_key = _eval_key(run.seed)
        self.training, self.evaluating = jax.device_put(np.asarray(False)), jax.device_put(np.asarray(True))

    def run_chunk(self, state, conditions):
        """One training chunk: (state, per-episode metrics (L, updates, trials)); donates `state`."""
        state, metrics, _ = self.chunk(state, conditions, self.eval_key, self.training)
        return state, metrics

    def evaluate_lanes(self, state, conditions):
        """The lanes' `eval_episodes` episodes with their weights fixed, by the chunk's program:
        (state, (summaries, EvalSteps)) with (L, episodes[, steps]) leaves; donates `state` and
        returns it unchanged."""
        state, _, ev = self.chunk(state, conditions, self.eval_key, self.evaluating)
        return state, _lane_episodes(ev, self.run.eval_episodes)

    def evaluate(self, state):
        """`evaluate_lanes` on all of the run's lanes."""
        return self.evaluate_lanes(state, self.conditions)

    def grid(self, tree, n_conditions=None):
        """Host copy with the lane axis split into (condition, seed); `n_conditions` for a subset
        of whole conditions' lanes (default: all of the run's)."""
        C, S = n_conditions or len(self.run.conditions), self.run.n_seeds
        return jax.tree.map(lambda x: np.asarray(x).reshape(C, S, *np.shape(x)[1:]), _fetch(tree))


class Layout(NamedTuple):
    """What a run's tables and figures name and read: the run, its conditions (lane-major order)
    and their Fig. 2c panels, and the task's control step and contact distance."""

    name: str
    n_seeds: int
    n_episodes: int
    n_neurons: int
    conditions: tuple  # names
    panels: tuple  # a Fig. 2c panel per condition
    control_dt_s: float
    contact_distance_m: float


def layout(run: RunConfig) -> Layout:
    """The names, panels and task constants the run's tables and figures read (`results`)."""
    return Layout(name=run.name, n_seeds=run.n_seeds, n_episodes=run.n_episodes, n_neurons=run.agent.reservoir.n_neurons,
                  conditions=tuple(c.name for c in run.conditions),
                  panels=tuple(c.panel or run.name for c in run.conditions), control_dt_s=run.env.control_dt_s,
                  contact_distance_m=run.env.reward.contact_distance_m)


def _fetch(tree):
    """Device -> host; across processes (multi-host runs) via an all-gather."""
    if jax.process_count() > 1:
        from jax.experimental import multihost_utils

        return multihost_utils.process_allgather(tree, tiled=True)
    return jax.device_get(tree)


def estimated_bytes_per_device(run: RunConfig) -> int:
    """A lower bound of the device memory the training chunk holds live, per device: each lane's
    input synapses (N x 60) and, per trial, its e-prop carry (3 arrays of N x 2) twice (the
    auto-reset loop computes the next update's state beside the current one) and one control
    window's input currents (T x N), in float32. XLA's temporaries come on top."""
    n = run.agent.reservoir.n_neurons
    k = run.agent.readout.trials_per_update
    window = run.agent.reservoir.window_steps(run.env.control_dt_s)
    per_lane = 4 * (n * 6 * run.agent.encoder.n_per_variable + k * (2 * 6 * n + window * n))
    return per_lane * -(-len(run.conditions) * run.n_seeds // mesh_size(run, jax.device_count()))


def device_memory_bytes() -> int | None:
    """Memory of the first device (a GPU's allocator limit; the host's RAM for the CPU)."""
    stats = jax.devices()[0].memory_stats() or {}
    if "bytes_limit" in stats:
        return int(stats["bytes_limit"])
    if jax.devices()[0].platform == "cpu":
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    return None


# the share of a device's memory the lower bound above may claim: XLA's temporaries, the compiler
# and the rest of the process need the remainder
MEMORY_SHARE = 0.5


def check_memory(run: RunConfig) -> None:
    """Refuse, before compiling, a run whose lanes cannot fit the device's memory: their lower
    bound (`estimated_bytes_per_device`) may take at most MEMORY_SHARE of it. The CPU's host
    devices (`cpu_devices`) share the host's memory, so there the bound of all of them counts."""
    need, have = estimated_bytes_per_device(run), device_memory_bytes()
    if have is None:
        return
    lanes = len(run.conditions) * run.n_seeds
    if jax.devices()[0].platform == "cpu":
        devices = mesh_size(run, jax.device_count())
        total = need * devices
        if total > MEMORY_SHARE * have:
            raise ConfigError(f"{lanes} lanes of {run.agent.reservoir.n_neurons} neurons need at least "
                              f"{total / 2**30:.1f} GiB of host memory ({devices} CPU device(s) sharing it), more "
                              f"than {MEMORY_SHARE:.0%} of its {have / 2**30:.1f} GiB (the rest is for XLA's "
                              "temporaries, the compiler and the process); run fewer seeds, conditions or neurons")
        return
    if need > MEMORY_SHARE * have:
        raise ConfigError(f"{lanes} lanes of {run.agent.reservoir.n_neurons} neurons need at least "
                          f"{need / 2**30:.1f} GiB per device, more than {MEMORY_SHARE:.0%} of its "
                          f"{have / 2**30:.1f} GiB (the rest is for XLA's temporaries, the compiler and the "
                          "process); run fewer seeds or conditions, or spread them over more devices")


def mesh_size(run: RunConfig, visible: int) -> int:
    """The devices the lanes are sharded over: `run.n_devices`, or for 0 the most of the `visible`
    ones that the lanes (conditions x seeds) divide over."""
    lanes = len(run.conditions) * run.n_seeds
    return run.n_devices or max(d for d in range(1, visible + 1) if lanes % d == 0)


def use_cpu_devices(n) -> None:
    """Split the CPU into n host devices (`jax_num_cpu_devices`; `RunConfig.cpu_devices`), unless
    XLA_FLAGS forces a count. A process-wide JAX setting that only holds before JAX's backend
    starts: the command-line entry points call it first, with the value as composed (a value
    that is not an integer >= 1 is left to the config's validation to refuse); in a process
    whose backend has already started (a caller that ran JAX before) the devices stay as they are."""
    if type(n) is not int or n < 1 or "xla_force_host_platform_device_count" in os.environ.get("XLA_FLAGS", ""):
        return
    try:
        jax.config.update("jax_num_cpu_devices", n)
    except RuntimeError:  # the backend has started
        pass


def use_partitioner(run: RunConfig) -> None:
    """On the CPU, the SPMD partitioner `run.cpu_partitioner` for the programs lowered from now
    on (`jax_use_shardy_partitioner`; a process-wide JAX setting in the programs' cache keys, so
    the command-line entry points call it before building a Runner; `quiet_libraries` hides
    GSPMD's deprecation warning). Where this JAX has no GSPMD, Shardy."""
    if jax.default_backend() != "cpu":
        return
    try:
        jax.config.update("jax_use_shardy_partitioner", run.cpu_partitioner == "shardy")
    except AttributeError:  # a JAX with Shardy only
        pass


def use_compilation_cache(run: RunConfig) -> None:
    """Turn on JAX's persistent compilation cache at `run.compilation_cache_dir` (None: leave it
    off), so a rerun or a run of the same shapes skips compiling. A process-wide JAX setting:
    only the command-line entry points call it."""
    if run.compilation_cache_dir:
        jax.config.update("jax_compilation_cache_dir", os.path.abspath(os.path.expanduser(run.compilation_cache_dir)))


def quiet_libraries() -> None:
    """Silence the libraries' start-up chatter (JAX's platform probes, orbax's per-save lines)."""
    for name in ("absl", "jax._src.xla_bridge", "jax._src.compiler", "orbax"):
        logging.getLogger(name).setLevel(logging.ERROR)
    # C++ warnings off (XLA's and GSPMD's), errors kept, unless TF_CPP_MIN_LOG_LEVEL asks for
    # another level than "1", the one JAX sets when imported; jaxlib read it when it loaded, so its
    # C++ logging takes the level now
    if os.environ.get("TF_CPP_MIN_LOG_LEVEL", "1") == "1":
        os.environ["TF_CPP_MIN_LOG_LEVEL"] = "2"
    try:
        from jax._src.lib import utils

        utils.absl_set_min_log_level(int(os.environ["TF_CPP_MIN_LOG_LEVEL"]))
    except (ImportError, AttributeError, ValueError):
        pass
    os.environ.setdefault("GRPC_VERBOSITY", "ERROR")
