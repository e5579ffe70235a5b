"""Typed configuration of the whole system; every constant carries its unit in its name.

The dataclasses here are *static* configuration (hashable, frozen): they fix array shapes and the
compiled program. Quantities that vary between lanes of one program (puck start distributions,
encoder ranges, rule settings) live in pytrees built from them (`task.env.TaskParams`,
`encoder.EncoderParams`, `readout.RuleParams`, `train.conditions_pytree`). The parts' configs come
first, then the trainer's (`TrainConfig`) and the run's (`RunConfig`, its conditions and readout
variants). The module imports the standard library only: each `validate` checks its own fields
(the schema); the checks that need the physics (a registered backend, a puck start on the table)
run where the run is built (`running.experiment.build_run_config`, `physics.check_backend`,
`physics.geometry.check_puck_start`).
Facts cited as "docs/facts.md §n" are the numbers taken from the paper and the reference environment.
"""

from __future__ import annotations

import dataclasses
import math
import re
import typing
from typing import Any, Dict, Optional, Tuple

# Robot frame = world frame shifted by +1.51 m in x (docs/facts.md §1).
ROBOT_BASE_WORLD_X_M = -1.51
# The reference model's puck slide damping (docs/facts.md §2): `env.table.puck_damping_Nspm=0.005`.
REFERENCE_PUCK_DAMPING_NSPM = 0.005
N_OBS = 6  # the observed variables (x_p, y_p, v_x, v_y, x_ee, y_ee), robot frame (docs/facts.md §4)


class ConfigError(ValueError):
    """A configuration value is invalid; raised before anything is compiled."""


def check(cond: bool, msg: str) -> None:
    """ConfigError(msg) unless cond."""
    if not cond:
        raise ConfigError(msg)


@dataclasses.dataclass(frozen=True)
class TableConfig:
    """Table, rims and puck (docs/facts.md §2). Lengths in world frame, metres."""

    half_length_m: float = 0.974  # inner rim faces at world x = +-0.974
    half_width_m: float = 0.519  # inner rim faces at world y = +-0.519
    goal_half_width_m: float = 0.125  # goal mouth |y| < 0.125 in both end rims
    rim_radius_m: float = 0.045  # rims are capsules of half the 0.09 m rim width
    puck_radius_m: float = 0.03165
    puck_height_m: float = 0.01  # centre of the contact geometry above the surface
    puck_mass_kg: float = 0.01
    puck_inertia_kgm2: Tuple[float, float, float] = (2.5e-6, 2.5e-6, 5e-6)
    # slide joints x, y: the reference model's (a 2 s time constant). 0.0 is the paper's
    # "frictionless puck dynamics", an option (docs/model.md, experiments/fidelity/)
    puck_damping_Nspm: float = REFERENCE_PUCK_DAMPING_NSPM
    puck_yaw_damping_Nmsprad: float = 2e-6
    rim_solref: Tuple[float, float] = (0.0075, 0.1)  # (time constant s, damping ratio)
    rim_solimp: Tuple[float, ...] = (0.99, 0.999, 0.001, 0.5, 2.0)
    rim_friction: float = 10000.0  # tangential; the reference's rim is near no-slip
    rim_condim: int = 3
    mallet_radius_m: float = 0.04815
    mallet_solref: Tuple[float, float] = (0.02, 0.3)
    mallet_solimp: Tuple[float, ...] = (0.9, 0.95, 0.001, 0.5, 2.0)
    timestep_s: float = 0.001
    solver_iterations: int = 1  # Newton; 1 skips MJX's solver while_loop (speed: experiments/benchmarks/levers.md)
    solver_ls_iterations: int = 4  # the model's linesearch cap, as plain MuJoCo runs it
    mjx_ls_iterations: int = 1  # MJX's linesearch cap: same MJX physics as 4 here (tests/test_table.py), fewer loops per substep
    cone: str = "elliptic"  # friction cone: "elliptic" (the reference's) or "pyramidal" (fewer MJX kernels; rim_friction <= 10)
    fuse_static_bodies: bool = True  # MuJoCo's fusestatic: joint-less bodies merge into their parents (same dynamics, shallower tree)
    warmstart: bool = True  # the solver starts from the previous step's acceleration where that costs less

    def validate(self) -> None:
        check(self.puck_radius_m > 0 and self.mallet_radius_m > 0, "radii must be positive")
        check(0 < self.goal_half_width_m < self.half_width_m, "goal mouth must fit the end rim")
        check(self.timestep_s > 0, "timestep_s must be positive")
        check(self.solver_iterations >= 1 and self.solver_ls_iterations >= 1 and self.mjx_ls_iterations >= 1,
              "solver_iterations, solver_ls_iterations and mjx_ls_iterations must be >= 1, got "
              f"{self.solver_iterations}, {self.solver_ls_iterations}, {self.mjx_ls_iterations}")
        check(self.rim_condim in (1, 3), "rim_condim must be 1 or 3")
        check(self.cone in ("elliptic", "pyramidal"), f"cone must be 'elliptic' or 'pyramidal', got {self.cone!r}")
        check(self.cone == "elliptic" or self.rim_friction <= 10.0,
              f"a pyramidal cone needs rim_friction <= 10 (its edges mix friction into the normal direction; "
              f"the reference's no-slip 1e4 stops the puck dead at the rim), got {self.rim_friction}")


@dataclasses.dataclass(frozen=True)
class ArmConfig:
    """The 3-joint planar arm and its joint controller (docs/facts.md §3)."""

    link_lengths_m: Tuple[float, float, float] = (0.55, 0.44, 0.44)
    link_masses_kg: Tuple[float, float, float] = (3.0, 2.0, 2.0)
    link_com_m: Tuple[float, float, float] = (0.25, 0.2, 0.2)
    link_inertia_kgm2: Tuple[Tuple[float, float, float], ...] = (
        (0.064375, 0.064375, 0.00375),
        (0.0335, 0.0335, 0.003),
        (0.0335, 0.0335, 0.003),
    )
    hand_mass_kg: float = 0.1
    ee_mass_kg: float = 0.1
    joint_range_rad: Tuple[float, float, float] = (2.9670597283903604, 1.8, 2.0943951023931953)
    joint_velocity_limit_radps: Tuple[float, float, float] = (math.pi / 2, math.pi / 2, 2 * math.pi / 3)
    torque_limit_Nm: Tuple[float, float, float] = (100.0, 50.0, 30.0)
    kp_Nmprad: Tuple[float, float, float] = (960.0, 480.0, 240.0)
    kd_Nmsprad: Tuple[float, float, float] = (60.0, 20.0, 4.0)
    velocity_filter_new: float = 0.274  # qd_f <- 0.274 qd + 0.726 qd_f (reference controller)
    # Inverse kinematics: targets are clipped to this annulus around the base (robot frame).
    # Near full stretch (1.43 m) dq/dr diverges; 1.25 m keeps joint 2 within its speed limit.
    ik_min_radius_m: float = 0.30
    ik_max_radius_m: float = 1.25
    initial_joint_pos_rad: Optional[Tuple[float, float, float]] = None  # None: IK of home target

    @property
    def reach_m(self) -> float:
        return float(sum(self.link_lengths_m))

    def validate(self) -> None:
        check(all(l > 0 for l in self.link_lengths_m), "link lengths must be positive")
        check(0 < self.ik_min_radius_m < self.ik_max_radius_m < self.reach_m,
              f"need 0 < ik_min_radius_m < ik_max_radius_m < reach {self.reach_m:.3f} m")
        check(0 < self.velocity_filter_new <= 1, "velocity_filter_new must be in (0, 1]")


@dataclasses.dataclass(frozen=True)
class PrimitiveConfig:
    """Two motion primitives (paper Methods): task-space quintic splines to fixed targets.

    The paper gives no durations; 0.6 s per primitive is chosen on tuning seeds from the
    authors' start (`experiments/setup/README.md`): of 0.45-0.85 s it meets the most of the
    paper's Fig. 2c targets under Eq. 1 as printed. The puck crosses the centre line 0.2-0.4 s
    after its launch, so a slower stroke reaches it only when the agent commits at once. A stroke
    this fast commands joint velocities above the limits in places; the controller clips them.
    """

    home_xy_m: Tuple[float, float] = (0.70, 0.0)  # action 0, robot frame
    forward_xy_m: Tuple[float, float] = (1.50, 0.0)  # action 1, robot frame (beyond reach)
    home_duration_s: float = 0.6
    forward_duration_s: float = 0.6
    # False: a primitive is re-planned whenever the action changes. True: a started primitive
    # runs to its end, and an action that differs from it takes effect only then (one reading
    # of the paper's "executed as open-loop trajectories"); the agent's own choice is still the
    # action its learning rule sees
    commit: bool = False

    def validate(self) -> None:
        check(self.home_duration_s > 0 and self.forward_duration_s > 0,
              "primitive durations must be positive")


@dataclasses.dataclass(frozen=True)
class RewardConfig:
    """Paper Eq. 2."""

    success_x_m: float = 1.5
    success_vx_mps: float = 0.1
    success_reward: float = 20.0
    contact_distance_m: float = 0.08
    contact_gain_per_mps: float = 0.2
    step_penalty: float = -0.1


PLANAR_KERNELS = ("auto", "xla", "xla_grouped", "substep", "control_step")  # EnvConfig.planar_kernel
KERNEL_READS = ("rows", "loop")  # EnvConfig.planar_kernel_reads (physics.lanes.read_rows)


@dataclasses.dataclass(frozen=True)
class EnvConfig:
    table: TableConfig = TableConfig()
    arm: ArmConfig = ArmConfig()
    primitives: PrimitiveConfig = PrimitiveConfig()
    reward: RewardConfig = RewardConfig()
    n_substeps: int = 20  # 1 kHz physics per 50 Hz control step
    time_limit_s: float = 2.0
    substep_unroll: int = 1  # physics substeps per loop iteration on the accelerator (speed only)
    # physics backend, a name of `physics.BACKENDS` (docs/physics.md): "planar" (physics/planar/:
    # MJX's pipeline ported to this model's 6 dofs and 7 contact pairs, elementwise over lanes;
    # the default on every platform, the fastest there with the JAX backend's results:
    # experiments/benchmarks/), "jax" (MJX's JAX pipeline) or "warp" (MJX's MuJoCo Warp
    # kernels, package warp-lang)
    mjx_impl: str = "planar"
    # planar physics as: "xla" (elementwise XLA ops), "xla_grouped" (the same, the solver's
    # warm-start contexts, line-search points and bracketing updates each computed by one XLA
    # kernel: faster on the CPU, the same arithmetic to float rounding), Pallas kernels over all lanes, one a "substep"
    # or one a "control_step" (the controller and all substeps; on a CPU kernels run in Pallas's
    # slow interpreter, for tests), or "auto" (control_step on a GPU, else xla_grouped)
    planar_kernel: str = "auto"
    # how those Pallas kernels read their input rows (`physics.lanes.read_rows`, the same values
    # either way): "loop", one load in a short loop a run of up to 8 rows, each row kept by a
    # select, or "rows", one load a row. Triton's coalescing pass walks the whole kernel once per
    # load, so "loop" compiles the control-step kernel 4.8-5.4x faster in Triton's own compiler,
    # and LLVM unrolls the loops back into the "rows" form's loads and selects (the same counts in
    # the PTX; experiments/benchmarks/README.md, 2026-12-25)
    planar_kernel_reads: str = "loop"
    warp_max_lanes: int = 8192  # Warp backend: lanes one program may run (its contact pool's size)

    def resolve(self, platform: str) -> "EnvConfig":
        """The config with its "auto" choice made for a JAX platform ("gpu", "cpu", ...):
        planar_kernel control_step on a GPU, else xla_grouped."""
        kernel = ("control_step" if platform == "gpu" else "xla_grouped") if self.planar_kernel == "auto" else self.planar_kernel
        return dataclasses.replace(self, planar_kernel=kernel)

    @property
    def control_dt_s(self) -> float:
        return self.n_substeps * self.table.timestep_s

    @property
    def max_steps(self) -> int:
        return int(round(self.time_limit_s / self.control_dt_s))

    def validate(self) -> None:
        self.table.validate()
        self.arm.validate()
        self.primitives.validate()
        check(self.n_substeps >= 1, "n_substeps must be >= 1")
        check(self.substep_unroll >= 1, "substep_unroll must be >= 1")
        check(self.mjx_impl != "planar" or self.table.fuse_static_bodies,
              "mjx_impl=planar is written for the fused body tree: env.table.fuse_static_bodies=false needs mjx_impl=jax")
        check(self.planar_kernel in PLANAR_KERNELS, f"planar_kernel must be one of {PLANAR_KERNELS}, got {self.planar_kernel!r}")
        check(self.planar_kernel_reads in KERNEL_READS,
              f"planar_kernel_reads must be one of {KERNEL_READS}, got {self.planar_kernel_reads!r}")
        check(self.warp_max_lanes >= 1, f"warp_max_lanes must be >= 1, got {self.warp_max_lanes}")
        check(self.time_limit_s > 0, f"time_limit_s must be positive, got {self.time_limit_s}")
        check(self.max_steps >= 1, "time_limit_s is shorter than one control step")



VELOCITY_SPANS = ("symmetric", "launch")


@dataclasses.dataclass(frozen=True)
class EncoderConfig:
    """Population encoder (paper Methods, Input layer; docs/facts.md §5).

    Each of the 6 observed variables drives n_per_variable Gaussian-tuned generators whose
    centres span the variable's range; the tuning width is width_factor times the centre
    spacing. Positions use the table extents (robot frame). Velocities use [-v, v] with v the
    condition's maximum speed (the paper's adaptive precision), stationary_velocity_range_mps for
    a condition whose puck starts at rest, unless velocity_range_mps fixes it for all.
    velocity_span "launch" instead spans each velocity component that the launch varies over
    that component's launch range (heading -90 deg, speeds [a, b]: v_y cells over [-b, -a]); a
    component the launch does not vary keeps [-v, v]. The paper says "adaptive-precision" and
    names the network's "finite resolution"; it gives no range.
    """

    n_per_variable: int = 10
    peak_rate_hz: float = 140.0
    width_factor: float = 1.0
    phase: float = 0.5  # regular trains: spike k at (k + 1 - phase) / rate within each window
    velocity_range_mps: Optional[float] = None
    stationary_velocity_range_mps: float = 1.0
    velocity_span: str = "symmetric"  # "symmetric": [-v, v]; "launch": the launch's range per component

    def validate(self) -> None:
        check(self.velocity_span in VELOCITY_SPANS, f"encoder.velocity_span must be one of {VELOCITY_SPANS}, got {self.velocity_span!r}")
        check(self.n_per_variable >= 2, "encoder.n_per_variable must be >= 2")
        check(0 < self.peak_rate_hz <= 1000.0, "encoder.peak_rate_hz must be in (0, 1000] (1 kHz steps)")
        check(self.width_factor > 0, "encoder.width_factor must be positive")
        check(0 <= self.phase < 1, "encoder.phase must be in [0, 1)")
        check(self.velocity_range_mps is None or self.velocity_range_mps > 0, "encoder.velocity_range_mps must be positive")


RESERVOIR_MODELS = ("adex", "rate", "none")  # the names of agent.WINDOWS
WINDOW_FORMS = ("scan", "fused", "auto")  # reservoir.window_form: how run_window runs the time loop
FUSED_KERNELS = ("one_kernel", "xla", "auto")  # reservoir.fused_kernel: how the fused window becomes one kernel
INPUT_PRODUCTS = ("weights", "multiplicities", "auto")  # reservoir.input_product: reservoir.input_current's form


@dataclasses.dataclass(frozen=True)
class ReservoirConfig:
    """DYNAP-SE-like AdEx reservoir (docs/facts.md §5). Currents in pA, times in ms."""

    n_neurons: int = 1020
    fan_in: int = 8  # random input connections per neuron (see `connectivity`)
    max_multiplicity: int = 4  # integer weight multiplicity 1..max
    # "distinct": fan_in distinct generators, each of multiplicity 1..max (total weight up to
    # fan_in x max). "partition": fan_in connections in total, split into multiplicities 1..max
    # over distinct generators (the Pong predecessor's `set_all_to_all`: about 3.6 generators
    # and total weight fan_in per neuron for 8 and 4)
    connectivity: str = "distinct"
    # share of each neuron's input connections made through the chip's inhibitory (GABA-type)
    # DPI synapse instead of its excitatory one: drawn per connection from the reservoir seed,
    # their jumps subtract from the synapse current (same time constant and weight); 0 = all
    # excitatory, the paper's "fixed random input synapses" read as one synapse type
    inhibitory_fraction: float = 0.0
    dt_ms: float = 1.0
    tau_mem_ms: float = 20.0
    tau_syn_ms: float = 10.0
    tau_ahp_ms: float = 50.0
    refractory_ms: float = 2.0
    gain_ratio: float = 3.0  # I_gain / I_tau
    weight_pA: float = 60.0  # DPI jump per input spike and unit multiplicity
    dc_pA: float = 0.0
    threshold_pA: float = 1000.0  # spike when I_mem crosses it
    reset_pA: float = 0.0
    feedback_gain: float = 2.0  # positive (exponential-like) feedback amplitude, relative to I_mem
    feedback_threshold_pA: float = 600.0
    feedback_norm_pA: float = 60.0
    ahp_jump_pA: float = 40.0  # adaptation current added per output spike
    mismatch_cv: float = 0.2  # multiplicative Gaussian device mismatch, per neuron and parameter
    noise_pA: float = 0.0  # std of white current noise per 1 ms step (0 = deterministic)
    # control windows the reservoir and the readout filter run on an episode's first observation
    # before its first action (0: both start at rest, as the paper's per-episode reset reads)
    preroll_windows: int = 0
    scan_unroll: int = 20  # time steps per loop iteration of window_form=scan (speed only, same result)
    # the window's time loop (speed only, the same numbers bit for bit at the control step's 20
    # steps, tests/test_reservoir.py; at other window lengths LLVM may contract the two forms'
    # multiply-adds differently, an ulp in a few currents): "scan" (lax.scan, scan_unroll steps
    # an iteration), "fused" (the steps written out, all of the window's outputs from one XLA
    # kernel: reservoir.fused_steps) or "auto" (fused on every platform: faster on the CPU and on a
    # GPU, experiments/benchmarks/README.md; run_window chooses, so a run's recorded config keeps "auto")
    window_form: str = "auto"
    # how the fused window's five outputs (four currents, the counts) come from one kernel (speed
    # only, the same numbers): "one_kernel" (through one variadic reduction, one_kernel.py: XLA's
    # CPU compiler otherwise gives each output its own kernel), "xla" (XLA's own multi-output
    # fusion, which on a GPU computes them in one kernel, where one_kernel's reduction evaluates
    # the window for both of its copies) or "auto" (one_kernel on the CPU, else xla:
    # experiments/benchmarks/README.md, 2026-12-25 H100 record)
    fused_kernel: str = "auto"
    # the window's input currents tau_syn sum_j w_ij S_j (reservoir.input_current): "weights"
    # (the float32 spikes x weights product: each neuron's sum rounded synapse by synapse, in the
    # order the matrix product takes; at JAX's default matmul precision, which on an H100 or H200
    # runs it as TF32, the weights rounded to a 10-bit mantissa: experiments/benchmarks/README.md,
    # 2026-12-25 H200 profile), "multiplicities" (spike counts x integer multiplicities as
    # an int8 x int8 -> int32 product, exact in any order, times each neuron's weight: one
    # rounding) or "auto" (multiplicities on the CPU, where the int8 product reads a quarter of
    # the weights' bytes, else weights; a run records the form it chose). The two agree to
    # float32 rounding (TF32's where the weights' product runs as TF32); runs written before this
    # option used weights (rundir.VALUE_BEFORE_OPTION)
    input_product: str = "auto"
    # the multiplicities' product over the window's active inputs only: the encoder bounds how
    # many generators spike in one window (encoder.max_active_inputs: 24 of 60 by default), so
    # reservoir.synapse_terms gathers those inputs' rows and the sum runs over them, the same
    # integers (speed only, the same numbers; no effect on input_product=weights). The fused
    # window sums the multiplicities' terms inside its kernel either way
    compact_inputs: bool = True
    # "adex": the DYNAP-SE reservoir above. "none": no reservoir, the readout reads the encoder's
    # spike trains (their window counts) directly, the "does the reservoir matter?" baseline;
    # n_neurons must then be the encoder's 6 x n_per_variable. "rate": the same units, synapses
    # and mismatch without spikes (reservoir.rate_window: each unit's LIF rate of its synaptic
    # drive, summed over the window), the non-spiking random-feature baseline
    model: str = "adex"

    def resolve(self, platform: str) -> "ReservoirConfig":
        """The config with its "auto" forms chosen for a JAX platform: the fused window on every
        platform, grouped by one_kernel on the CPU and by XLA elsewhere; the multiplicities'
        product on the CPU, else the weights' product."""
        cpu = platform == "cpu"
        form = "fused" if self.window_form == "auto" else self.window_form
        kernel = ("one_kernel" if cpu else "xla") if self.fused_kernel == "auto" else self.fused_kernel
        product = ("multiplicities" if cpu else "weights") if self.input_product == "auto" else self.input_product
        return dataclasses.replace(self, window_form=form, fused_kernel=kernel, input_product=product)

    def window_steps(self, control_dt_s: float) -> int:
        """Reservoir steps (of dt_ms) in one control step of control_dt_s seconds."""
        return int(round(control_dt_s * 1000.0 / self.dt_ms))

    def validate(self) -> None:
        check(self.n_neurons >= 1, f"reservoir.n_neurons must be >= 1, got {self.n_neurons}")
        check(1 <= self.fan_in, "reservoir.fan_in must be >= 1")
        check(self.max_multiplicity >= 1, "reservoir.max_multiplicity must be >= 1")
        check(self.connectivity in ("distinct", "partition"),
              f"reservoir.connectivity must be 'distinct' or 'partition', got {self.connectivity!r}")
        for name in ("dt_ms", "tau_mem_ms", "tau_syn_ms", "tau_ahp_ms", "gain_ratio", "threshold_pA"):
            check(getattr(self, name) > 0, f"reservoir.{name} must be positive")
        check(0.0 <= self.inhibitory_fraction <= 1.0,
              f"reservoir.inhibitory_fraction must be in [0, 1], got {self.inhibitory_fraction}")
        check(self.refractory_ms >= 0 and self.mismatch_cv >= 0 and self.noise_pA >= 0,
              "reservoir.refractory_ms, mismatch_cv and noise_pA must be >= 0")
        check(self.reset_pA < self.threshold_pA, "reservoir.reset_pA must be below threshold_pA")
        check(self.scan_unroll >= 1, "reservoir.scan_unroll must be >= 1")
        check(self.window_form in WINDOW_FORMS, f"reservoir.window_form must be one of {WINDOW_FORMS}, got {self.window_form!r}")
        check(self.fused_kernel in FUSED_KERNELS,
              f"reservoir.fused_kernel must be one of {FUSED_KERNELS}, got {self.fused_kernel!r}")
        check(self.input_product in INPUT_PRODUCTS,
              f"reservoir.input_product must be one of {INPUT_PRODUCTS}, got {self.input_product!r}")
        check(self.max_multiplicity <= 127, "reservoir.max_multiplicity must be <= 127 (stored as int8)")
        check(self.preroll_windows >= 0, f"reservoir.preroll_windows must be >= 0, got {self.preroll_windows}")
        check(self.model in RESERVOIR_MODELS, f"reservoir.model must be one of {RESERVOIR_MODELS}, got {self.model!r}")


@dataclasses.dataclass(frozen=True)
class ReadoutConfig:
    """Readout and e-prop learning (paper Eq. 1; docs/facts.md §5)."""

    n_actions: int = 2
    filter_frames: float = 2.0  # s <- exp(-1 / filter_frames) s + counts, per control step
    init_std: float = 0.001  # near-random start: logit spread ~0.1 at 1020 neurons (0.01 gives ~0.9)
    learning_rate: float = 2.5e-7  # plain SGD at 1020 neurons; scale ~1/N_neurons
    gamma: float = 0.998  # eligibility trace decay per control step
    trials_per_update: int = 2
    optimizer: str = "sgd"  # "sgd" (Eq. 1) or "adam"
    # 0: Eq. 1 as printed. > 0: a departure, a reward baseline (see readout.with_baseline): b, the
    # running mean of the episode return (reward units), moves by this fraction toward each update's mean
    baseline_rate: float = 0.0
    # 0: Eq. 1 as printed. In [0, 1): a departure, a preconditioner (see readout.damp_mean_direction)
    # that takes this fraction of the update along the direction of the mean filtered counts away
    mean_direction_damping: float = 0.0
    # 0: Eq. 1's constant step. > 0: update k (from 0) uses learning_rate x min(1, (k + 1) / warmup_updates)
    warmup_updates: int = 0
    # 0: Eq. 1's constant step. > 0: a step-size schedule (the paper gives no alpha, constant or not):
    # update k (from 0) uses learning_rate x 2^(-k / lr_half_life_updates), multiplied with any warm-up
    lr_half_life_updates: float = 0.0

    def validate(self) -> None:
        check(self.n_actions == 2, "readout.n_actions must be 2 (home, forward)")
        check(self.filter_frames > 0, "readout.filter_frames must be positive")
        check(self.learning_rate > 0, f"readout.learning_rate must be positive, got {self.learning_rate}")
        check(0 <= self.gamma <= 1, "readout.gamma must be in [0, 1]")
        check(self.trials_per_update >= 1, "readout.trials_per_update must be >= 1")
        check(self.optimizer in ("sgd", "adam"), f"readout.optimizer must be 'sgd' or 'adam', got {self.optimizer!r}")
        check(self.init_std >= 0, "readout.init_std must be >= 0")
        check(0 <= self.baseline_rate <= 1, f"readout.baseline_rate must be in [0, 1], got {self.baseline_rate}")
        check(self.warmup_updates >= 0, f"readout.warmup_updates must be >= 0, got {self.warmup_updates}")
        check(self.lr_half_life_updates >= 0,
              f"readout.lr_half_life_updates must be >= 0, got {self.lr_half_life_updates}")
        check(0 <= self.mean_direction_damping < 1,
              f"readout.mean_direction_damping must be in [0, 1), got {self.mean_direction_damping}")


# The ReadoutConfig fields that may differ between the lanes of one program (learner variants,
# a condition's own rule): the learning rule reads them from `readout.RuleParams`, a condition or
# variant sets them through `ReadoutOverrides` (below); both hold exactly these fields.
LANE_RULE_FIELDS = ("learning_rate", "mean_direction_damping", "warmup_updates", "baseline_rate", "lr_half_life_updates")


@dataclasses.dataclass(frozen=True)
class AgentConfig:
    encoder: EncoderConfig = EncoderConfig()
    reservoir: ReservoirConfig = ReservoirConfig()
    readout: ReadoutConfig = ReadoutConfig()

    def validate(self) -> None:
        try:
            self.encoder.validate()
            self.reservoir.validate()
            self.readout.validate()
        except ConfigError as e:  # the parts name themselves (readout.x); the agent's key is agent.readout.x
            raise ConfigError(f"agent.{e}") from None
        n_inputs = N_OBS * self.encoder.n_per_variable
        # a generator emits at most peak_rate dt + 1 spikes a step; the int8 product holds up to 127
        check(self.reservoir.input_product == "weights" or self.encoder.peak_rate_hz * self.reservoir.dt_ms * 1e-3 < 126,
              "agent.reservoir.input_product=multiplicities counts up to 126 input spikes a step: lower "
              "encoder.peak_rate_hz x reservoir.dt_ms or set agent.reservoir.input_product=weights")
        check(self.reservoir.model != "none" or self.reservoir.n_neurons == n_inputs,
              f"agent.reservoir.model=none reads the encoder's {n_inputs} spike trains: set reservoir.n_neurons={n_inputs}")


# ------------------------------------------------------------------ the trainer and the run
@dataclasses.dataclass(frozen=True)
class MlpBaselineConfig:
    """The policy-gradient baseline (`baselines/mlp.py`): a small MLP on the six raw observations,
    scaled to [-1, 1] by the condition's encoder ranges, trained by REINFORCE with a running-mean
    return baseline and Adam; the eligibility trace's decay and the trials per update are the
    readout's (`agent.readout.gamma`, `trials_per_update`), so the episodes compare one to one."""

    hidden: Tuple[int, ...] = (64, 64)  # tanh layers between the 6 inputs and the 2 logits
    learning_rate: float = 1e-3  # Adam's step
    baseline_rate: float = 0.1  # b <- b + rate (mean return of the update - b)

    def validate(self) -> None:
        check(all(h >= 1 for h in self.hidden), f"mlp.hidden sizes must be >= 1, got {list(self.hidden)}")
        check(self.learning_rate > 0, f"mlp.learning_rate must be positive, got {self.learning_rate}")
        check(0 <= self.baseline_rate <= 1, f"mlp.baseline_rate must be in [0, 1], got {self.baseline_rate}")


@dataclasses.dataclass(frozen=True)
class PpoBaselineConfig:
    """The PPO baseline (`baselines/ppo.py`, rejax's PPO on the gymnax environment): an actor and a
    critic MLP on the six raw observations (normalised by running mean and variance), clipped
    surrogate, GAE; `num_envs` episodes of a seed run side by side, each update reads
    num_envs x num_steps control steps. The defaults are rejax's for discrete control, except the
    smaller rollout (16 x 64 steps: about 20 updates per 1000 episodes of this task)."""

    num_envs: int = 16  # environments a seed steps side by side
    num_steps: int = 64  # control steps each environment adds to an update's batch
    num_epochs: int = 8  # passes over a batch
    num_minibatches: int = 8  # minibatches a pass is split into
    learning_rate: float = 3e-4  # Adam's step (actor and critic)
    max_grad_norm: float = 0.5  # gradients clipped to this global norm
    gamma: float = 0.99  # discount per control step
    gae_lambda: float = 0.95  # GAE's lambda
    clip_eps: float = 0.2  # the surrogate's and the value's clip
    ent_coef: float = 0.01  # entropy bonus
    vf_coef: float = 0.5  # value loss weight
    hidden: Tuple[int, ...] = (64, 64)  # layers of the actor and of the critic
    activation: str = "tanh"  # a flax.linen activation's name
    normalize_observations: bool = True  # running mean / variance normalisation of the six observations

    def validate(self) -> None:
        for name in ("num_envs", "num_steps", "num_epochs", "num_minibatches"):
            check(getattr(self, name) >= 1, f"ppo.{name} must be >= 1, got {getattr(self, name)}")
        check((self.num_envs * self.num_steps) % self.num_minibatches == 0,
              f"ppo.num_minibatches ({self.num_minibatches}) must divide num_envs x num_steps "
              f"({self.num_envs * self.num_steps})")
        check(self.learning_rate > 0, f"ppo.learning_rate must be positive, got {self.learning_rate}")
        check(self.max_grad_norm > 0, f"ppo.max_grad_norm must be positive, got {self.max_grad_norm}")
        check(0 < self.gamma <= 1 and 0 <= self.gae_lambda <= 1, "ppo.gamma must be in (0, 1] and gae_lambda in [0, 1]")
        check(self.clip_eps > 0 and self.ent_coef >= 0 and self.vf_coef > 0,
              "ppo.clip_eps and vf_coef must be positive, ent_coef >= 0")
        check(all(h >= 1 for h in self.hidden) and self.hidden, f"ppo.hidden sizes must be >= 1, got {list(self.hidden)}")
        check(self.activation in ("tanh", "relu", "swish", "gelu", "elu"),
              f"ppo.activation must be one of tanh, relu, swish, gelu, elu, got {self.activation!r}")


@dataclasses.dataclass(frozen=True)
class SensorConfig:
    """Static: the longest delay any lane uses (the history kept) and whether any lane is noisy."""

    max_delay_steps: int = 0
    noisy: bool = False

    @property
    def enabled(self) -> bool:
        return self.noisy or self.max_delay_steps > 0


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    """What the trainer's program needs (`train.make_train`): the physics, the agent, the run's
    length, the reset schedule and the static part of the observation model."""

    env: EnvConfig = EnvConfig()
    agent: AgentConfig = AgentConfig()
    n_episodes: int = 100
    auto_reset: bool = True  # start a seed's next update as soon as its trials end (speed only)
    sensor: SensorConfig = SensorConfig()  # static part of the conditions' observation model

    def validate(self) -> None:
        self.env.validate()
        self.agent.validate()
        k = self.agent.readout.trials_per_update
        if self.n_episodes < k or self.n_episodes % k:
            raise ConfigError(f"n_episodes ({self.n_episodes}) must be a positive multiple of "
                              f"readout.trials_per_update ({k})")

    @property
    def n_updates(self) -> int:
        return self.n_episodes // self.agent.readout.trials_per_update


@dataclasses.dataclass(frozen=True)
class ReadoutOverrides:
    """A condition's own learning-rule settings, one optional field per name of
    `LANE_RULE_FIELDS` (the `ReadoutConfig` fields a lane may vary, `readout.RuleParams`); None
    keeps the run's `agent.readout` value, and the rest of `agent.readout` fixes the program."""

    learning_rate: Optional[float] = None
    mean_direction_damping: Optional[float] = None
    warmup_updates: Optional[int] = None
    baseline_rate: Optional[float] = None
    lr_half_life_updates: Optional[float] = None

    def set_fields(self) -> Dict[str, Any]:
        return {k: v for k, v in dataclasses.asdict(self).items() if v is not None}

    def merged(self, other: "ReadoutOverrides") -> "ReadoutOverrides":
        """These overrides with `other`'s set fields on top."""
        return dataclasses.replace(self, **other.set_fields())


@dataclasses.dataclass(frozen=True)
class ReadoutVariant:
    """A learner variant: every condition of the run is run once per variant, as its own lanes of
    the same program, named `<condition>@<variant>`."""

    name: str = "default"
    readout: ReadoutOverrides = ReadoutOverrides()


@dataclasses.dataclass(frozen=True)
class ConditionConfig:
    """A puck start distribution (robot frame; see `task.env.TaskParams`) and, optionally, the
    condition's own learning-rule settings."""

    name: str = "stationary"
    x_m: float = 1.0
    y_m: float = 0.0
    x_window_m: float = 0.0
    y_window_m: float = 0.0  # start y uniform in [y_m - y_window_m / 2, y_m + y_window_m / 2] m
    speed_min_mps: float = 0.0
    speed_max_mps: float = 0.0
    heading_deg: float = -90.0  # launch direction, 0 = +x (away from the robot), -90 = toward -y
    # non-empty: the speed is drawn uniformly from this set (m/s, each inside [speed_min_mps,
    # speed_max_mps]) instead of uniformly from the range
    speeds_mps: Tuple[float, ...] = ()
    panel: str = ""  # Fig. 2c panel this condition is drawn in ("" = the run's name)
    readout: ReadoutOverrides = ReadoutOverrides()
    # the observation model (agent/sensor.py): Gaussian noise on the puck's observed position (m)
    # and velocity (m/s), and the observation's delay in control steps; 0: the paper's exact,
    # immediate observations
    sensor_position_noise_m: float = 0.0
    sensor_velocity_noise_mps: float = 0.0
    sensor_delay_steps: int = 0
    # this condition's reservoir device mismatch (a lane value: the same draws, scaled); None:
    # agent.reservoir.mismatch_cv
    mismatch_cv: Optional[float] = None


@dataclasses.dataclass(frozen=True)
class DistributedConfig:
    """Several hosts: one process per host, all running the same command.

    Under Slurm or Open MPI `enabled: true` is enough (JAX detects the rest); otherwise give the
    coordinator's host:port, the number of processes and this process's id.
    """

    enabled: bool = False
    coordinator_address: Optional[str] = None
    num_processes: Optional[int] = None
    process_id: Optional[int] = None


@dataclasses.dataclass(frozen=True)
class RunConfig:
    """One run of `sweep`: its conditions x seeds as lanes of one program, its length and chunks,
    where its programs are cached, and the physics and agent it trains."""

    name: str = "default"
    seed: int = 0  # reservoir seed s of the run uses fold_in(key(seed), s)
    n_seeds: int = 2
    n_episodes: int = 100
    chunk_episodes: int = 50  # checkpoint and progress granularity; does not change results
    eval_episodes: int = 4  # per condition and seed, before and after training
    auto_reset: bool = True  # a seed starts its next update as soon as its trials end (same results, faster)
    conditions: Tuple[ConditionConfig, ...] = (ConditionConfig(),)
    # non-empty: `experiment.expand_variants` replaces the conditions by conditions x variants
    # (variant-major), each named `<condition>@<variant>`, and empties this
    readout_variants: Tuple[ReadoutVariant, ...] = ()
    # devices to shard the lanes over; 0 = as many of the visible ones as divide the lanes. On a GPU
    # results do not depend on it; on the CPU a lane's float rounding depends on how many lanes
    # share its device's program (see cpu_devices)
    n_devices: int = 0
    # host devices the CPU is split into when the sweep runs there (JAX's jax_num_cpu_devices, set
    # at start-up; XLA_FLAGS's --xla_force_host_platform_device_count takes precedence): each device
    # runs its share of the lanes as its own program, so two cores run two streams of kernels
    # instead of one stream of mostly small ones (timings: experiments/benchmarks/README.md).
    # 1 = one device. A result key: LLVM's fused multiply-adds differ between vectorised and
    # scalar loops, so a lane's returns differ to float rounding with the lanes that share its
    # program. No effect on a GPU
    cpu_devices: int = 2
    # the SPMD partitioner of the sweep's programs on a CPU split into host devices (JAX's
    # jax_use_shardy_partitioner, set at start-up by `runner.use_partitioner`): "gspmd" (XLA's
    # older partitioner, which JAX deprecates) or "shardy" (JAX's default). The chunk is a
    # shard_map with every axis manual, so there is nothing to propagate, yet Shardy's pass walks
    # all of it: the smoke job's chunk spends 1.3 s of its 3.9 s of HLO passes there, and the job
    # starts about 1.4 s sooner with gspmd, the same episodes.csv (experiments/benchmarks/README.md).
    # Shardy where this JAX has no GSPMD; no effect on one device or on a GPU
    cpu_partitioner: str = "gspmd"
    distributed: DistributedConfig = DistributedConfig()
    # JAX's persistent compilation cache for the sweep's programs (None: off). Same results;
    # a rerun, a resume or a run that differs only in values (seed, condition values,
    # readout values) loads its programs instead of compiling them
    compilation_cache_dir: Optional[str] = "outputs/.jax_cache"
    # XLA's CPU fusion emitters for the sweep's programs (XLA's default: on). Off by default: the
    # smoke job starts faster on the CPU with the same successes and episode lengths (returns
    # equal to float rounding; experiments/benchmarks/README.md, levers.md); no effect on a GPU
    xla_cpu_fusion_emitters: bool = False
    # the vector width in bits LLVM prefers in the sweep's CPU programs (XLA's
    # xla_cpu_prefer_vector_width; its own default is 256): 0 = auto, 512 where the host CPU has
    # AVX-512 (`runner.host_vector_width`), else XLA's default; 128, 256 or 512 fix it. The
    # 2-core AVX-512 CPU runs the agent 1.27x faster at 512 with the same episodes.csv
    # (experiments/benchmarks/README.md); no effect on a GPU
    xla_cpu_vector_width: int = 0
    # LLVM's optimisation level for the sweep's CPU programs (XLA's xla_backend_optimization_level):
    # 0 = XLA's own (3, unless XLA_FLAGS sets another); 1, 2 or 3 set it. Level 1 compiles the
    # smoke job's programs faster and runs them slower, with the same successes and episode
    # lengths (returns equal to float rounding: LLVM contracts multiply-adds differently, so it is
    # a result key; experiments/benchmarks/README.md); no effect on a GPU
    xla_cpu_optimization_level: int = 0
    logger: str = "none"  # live curves per chunk: none, tensorboard or wandb (airhockey_jax.running.logger; results do not depend on it)
    env: EnvConfig = EnvConfig()
    agent: AgentConfig = AgentConfig()
    # the MLP baseline's learner (`python -m airhockey_jax.baselines.mlp`, keys mlp.*); the sweep
    # does not read it
    mlp: MlpBaselineConfig = MlpBaselineConfig()
    # the PPO baseline's learner (`python -m airhockey_jax.baselines.ppo`, keys ppo.*); the sweep
    # does not read it
    ppo: PpoBaselineConfig = PpoBaselineConfig()

    def train_config(self) -> TrainConfig:
        """The trainer's static config: the conditions' longest delay and whether any is noisy
        fix the observation model's shapes."""
        sensor = SensorConfig(max_delay_steps=max((c.sensor_delay_steps for c in self.conditions), default=0),
                              noisy=any(c.sensor_position_noise_m > 0 or c.sensor_velocity_noise_mps > 0
                                        for c in self.conditions))
        return TrainConfig(env=self.env, agent=self.agent, n_episodes=self.n_episodes, auto_reset=self.auto_reset,
                           sensor=sensor)

    def validate(self) -> None:
        self.train_config().validate()
        self.mlp.validate()
        self.ppo.validate()
        if self.n_devices < 0:
            raise ConfigError(f"n_devices must be >= 0, got {self.n_devices}")
        if self.cpu_devices < 1:
            raise ConfigError(f"cpu_devices must be >= 1, got {self.cpu_devices}")
        if self.cpu_partitioner not in ("gspmd", "shardy"):
            raise ConfigError(f"cpu_partitioner must be 'gspmd' or 'shardy', got {self.cpu_partitioner!r}")
        if self.xla_cpu_vector_width not in (0, 128, 256, 512):
            raise ConfigError(f"xla_cpu_vector_width must be 0 (auto), 128, 256 or 512, got {self.xla_cpu_vector_width}")
        if self.xla_cpu_optimization_level not in (0, 1, 2, 3):
            raise ConfigError(f"xla_cpu_optimization_level must be 0 (XLA's own), 1, 2 or 3, got {self.xla_cpu_optimization_level}")
        if not 0 <= self.seed < 2**32:  # JAX keys hold 32 bits of an integer seed: larger ones alias
            raise ConfigError(f"seed must be in [0, 2**32), got {self.seed}")
        for name in ("n_seeds", "eval_episodes"):
            if getattr(self, name) < 1:
                raise ConfigError(f"{name} must be >= 1, got {getattr(self, name)}")
        k = self.agent.readout.trials_per_update
        if self.chunk_episodes < k or self.chunk_episodes % k or self.n_episodes % self.chunk_episodes:
            raise ConfigError(f"chunk_episodes ({self.chunk_episodes}) must be a multiple of trials_per_update "
                              f"({k}) and divide n_episodes ({self.n_episodes})")
        if not self.conditions:
            raise ConfigError("at least one condition is required")
        names = [c.name for c in self.conditions]
        for n in names:  # a name labels files (agents, figures) and the <condition>@<variant> lanes
            if not re.fullmatch(r"[A-Za-z0-9_.+-]+(@[A-Za-z0-9_.+-]+)?", n) or n.split("@")[0] in (".", ".."):
                raise ConfigError(f"condition name {n!r} must be letters, digits and '.', '_', '+', '-' (it names "
                                  "files and the <condition>@<variant> lanes), non-empty and not '.' or '..'")
        if len(set(names)) != len(names):
            raise ConfigError(f"condition names must be unique, got {names}")
        if self.readout_variants:
            raise ConfigError("readout_variants are expanded into the conditions first (experiment.expand_variants)")
        for c in self.conditions:
            try:
                readout_of(self.agent.readout, c).validate()
            except ConfigError as e:
                raise ConfigError(f"condition {c.name!r}: {e}") from None
            if c.mismatch_cv is not None and c.mismatch_cv < 0:
                raise ConfigError(f"condition {c.name!r}: mismatch_cv must be >= 0, got {c.mismatch_cv}")
            if min(c.sensor_position_noise_m, c.sensor_velocity_noise_mps, c.sensor_delay_steps) < 0:
                raise ConfigError(f"condition {c.name!r}: sensor noise and delay must be >= 0, got "
                                  f"{c.sensor_position_noise_m} m, {c.sensor_velocity_noise_mps} m/s, "
                                  f"{c.sensor_delay_steps} steps")


def readout_of(readout: ReadoutConfig, c: "ConditionConfig") -> ReadoutConfig:
    """The run's readout config with condition c's own rule settings on top."""
    return dataclasses.replace(readout, **c.readout.set_fields())


# ------------------------------------------------------------------ dict <-> dataclasses
def _convert(tp, value, path: str):
    origin = typing.get_origin(tp)
    if dataclasses.is_dataclass(tp):
        if not isinstance(value, dict):
            raise ConfigError(f"{path} must be a mapping, got {value!r}")
        return from_dict(tp, value, path)
    if origin is tuple:
        args = typing.get_args(tp)
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{path} must be a list, got {value!r}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_convert(args[0], v, f"{path}[{i}]") for i, v in enumerate(value))
        if len(args) != len(value):
            raise ConfigError(f"{path} must have {len(args)} entries, got {len(value)}")
        return tuple(_convert(a, v, f"{path}[{i}]") for i, (a, v) in enumerate(zip(args, value)))
    if origin is typing.Union:  # Optional[x]
        if value is None:
            return None
        return _convert([a for a in typing.get_args(tp) if a is not type(None)][0], value, path)
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{path} must be a number, got {value!r}")
        if not math.isfinite(value):
            raise ConfigError(f"{path} must be a finite number, got {value!r}")
        return float(value)
    if tp is int:
        if isinstance(value, bool) or not (isinstance(value, int) or (isinstance(value, float) and value.is_integer())):
            raise ConfigError(f"{path} must be an integer, got {value!r}")
        return int(value)
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{path} must be true or false, got {value!r}")
        return value
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"{path} must be a string, got {value!r}")
        return value
    return value


def from_dict(cls, data: Dict[str, Any], path: str = ""):
    """Build dataclass `cls` from a nested dict; unknown keys and wrong types raise ConfigError."""
    hints = typing.get_type_hints(cls)
    fields = {f.name for f in dataclasses.fields(cls)}
    key = lambda k: f"{path}.{k}" if path else k  # agent.readout.learning_rate, conditions[0].x_m
    unknown = sorted(set(data) - fields)
    if unknown:
        raise ConfigError(f"unknown config key(s) {[key(k) for k in unknown]}; valid keys here: {sorted(fields)}")
    kwargs = {k: _convert(hints[k], v, key(k)) for k, v in data.items()}
    return cls(**kwargs)


def to_dict(obj) -> Dict[str, Any]:
    """Plain nested dict (tuples as lists) of a dataclass, for YAML/JSON."""

    def conv(x):
        if dataclasses.is_dataclass(x):
            return {f.name: conv(getattr(x, f.name)) for f in dataclasses.fields(x)}
        if isinstance(x, tuple):
            return [conv(v) for v in x]
        return x

    return conv(obj)
