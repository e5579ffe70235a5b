name: inhibitory_0.75_reported
seed: 0
n_seeds: 10
n_episodes: 2000
chunk_episodes: 200
eval_episodes: 4
auto_reset: true
conditions:
- name: stationary
  x_m: 1.0
  y_m: 0.0
  x_window_m: 0.0
  y_window_m: 0.0
  speed_min_mps: 0.0
  speed_max_mps: 0.0
  heading_deg: -90.0
  speeds_mps: []
  panel: task generalization
  readout:
    learning_rate: null
    mean_direction_damping: null
    warmup_updates: null
    baseline_rate: null
    lr_half_life_updates: null
  sensor_position_noise_m: 0.0
  sensor_velocity_noise_mps: 0.0
  sensor_delay_steps: 0
  mismatch_cv: null
- name: lateral_constant
  x_m: 0.91
  y_m: -0.3
  x_window_m: 0.0
  y_window_m: 0.0
  speed_min_mps: 1.2
  speed_max_mps: 1.2
  heading_deg: 90.0
  speeds_mps: []
  panel: task generalization
  readout:
    learning_rate: null
    mean_direction_damping: null
    warmup_updates: null
    baseline_rate: null
    lr_half_life_updates: null
  sensor_position_noise_m: 0.0
  sensor_velocity_noise_mps: 0.0
  sensor_delay_steps: 0
  mismatch_cv: null
- name: speed_1.0-1.5
  x_m: 0.91
  y_m: -0.3
  x_window_m: 0.0
  y_window_m: 0.0
  speed_min_mps: 1.0
  speed_max_mps: 1.5
  heading_deg: 90.0
  speeds_mps: []
  panel: task generalization
  readout:
    learning_rate: null
    mean_direction_damping: null
    warmup_updates: null
    baseline_rate: null
    lr_half_life_updates: null
  sensor_position_noise_m: 0.0
  sensor_velocity_noise_mps: 0.0
  sensor_delay_steps: 0
  mismatch_cv: null
- name: speed_1.0-1.5_window_0.10
  x_m: 0.91
  y_m: -0.3
  x_window_m: 0.1
  y_window_m: 0.0
  speed_min_mps: 1.0
  speed_max_mps: 1.5
  heading_deg: 90.0
  speeds_mps: []
  panel: task generalization
  readout:
    learning_rate: null
    mean_direction_damping: null
    warmup_updates: null
    baseline_rate: null
    lr_half_life_updates: null
  sensor_position_noise_m: 0.0
  sensor_velocity_noise_mps: 0.0
  sensor_delay_steps: 0
  mismatch_cv: null
- name: speed_0.7-0.9
  x_m: 0.91
  y_m: -0.3
  x_window_m: 0.0
  y_window_m: 0.0
  speed_min_mps: 0.7
  speed_max_mps: 0.9
  heading_deg: 90.0
  speeds_mps: []
  panel: encoding range
  readout:
    learning_rate: null
    mean_direction_damping: null
    warmup_updates: null
    baseline_rate: null
    lr_half_life_updates: null
  sensor_position_noise_m: 0.0
  sensor_velocity_noise_mps: 0.0
  sensor_delay_steps: 0
  mismatch_cv: null
- name: speed_0.7-1.2
  x_m: 0.91
  y_m: -0.3
  x_window_m: 0.0
  y_window_m: 0.0
  speed_min_mps: 0.7
  speed_max_mps: 1.2
  heading_deg: 90.0
  speeds_mps: []
  panel: encoding range
  readout:
    learning_rate: null
    mean_direction_damping: null
    warmup_updates: null
    baseline_rate: null
    lr_half_life_updates: null
  sensor_position_noise_m: 0.0
  sensor_velocity_noise_mps: 0.0
  sensor_delay_steps: 0
  mismatch_cv: null
- name: speed_0.7-1.5
  x_m: 0.91
  y_m: -0.3
  x_window_m: 0.0
  y_window_m: 0.0
  speed_min_mps: 0.7
  speed_max_mps: 1.5
  heading_deg: 90.0
  speeds_mps: []
  panel: encoding range
  readout:
    learning_rate: null
    mean_direction_damping: null
    warmup_updates: null
    baseline_rate: null
    lr_half_life_updates: null
  sensor_position_noise_m: 0.0
  sensor_velocity_noise_mps: 0.0
  sensor_delay_steps: 0
  mismatch_cv: null
- name: speed_0.5-2.0
  x_m: 0.91
  y_m: -0.3
  x_window_m: 0.0
  y_window_m: 0.0
  speed_min_mps: 0.5
  speed_max_mps: 2.0
  heading_deg: 90.0
  speeds_mps: []
  panel: encoding range
  readout:
    learning_rate: null
    mean_direction_damping: null
    warmup_updates: null
    baseline_rate: null
    lr_half_life_updates: null
  sensor_position_noise_m: 0.0
  sensor_velocity_noise_mps: 0.0
  sensor_delay_steps: 0
  mismatch_cv: null
readout_variants: []
n_devices: 0
cpu_devices: 2
distributed:
  enabled: false
  coordinator_address: null
  num_processes: null
  process_id: null
compilation_cache_dir: /work/main/outputs/.jax_cache
xla_cpu_fusion_emitters: false
xla_cpu_vector_width: 0
logger: none
env:
  table:
    half_length_m: 0.974
    half_width_m: 0.519
    goal_half_width_m: 0.125
    rim_radius_m: 0.045
    puck_radius_m: 0.03165
    puck_height_m: 0.01
    puck_mass_kg: 0.01
    puck_inertia_kgm2:
    - 2.5e-06
    - 2.5e-06
    - 5.0e-06
    puck_damping_Nspm: 0.005
    puck_yaw_damping_Nmsprad: 2.0e-06
    rim_solref:
    - 0.0075
    - 0.1
    rim_solimp:
    - 0.99
    - 0.999
    - 0.001
    - 0.5
    - 2.0
    rim_friction: 10000.0
    rim_condim: 3
    mallet_radius_m: 0.04815
    mallet_solref:
    - 0.02
    - 0.3
    mallet_solimp:
    - 0.9
    - 0.95
    - 0.001
    - 0.5
    - 2.0
    timestep_s: 0.001
    solver_iterations: 1
    solver_ls_iterations: 4
    mjx_ls_iterations: 1
    cone: elliptic
    fuse_static_bodies: true
    warmstart: true
  arm:
    link_lengths_m:
    - 0.55
    - 0.44
    - 0.44
    link_masses_kg:
    - 3.0
    - 2.0
    - 2.0
    link_com_m:
    - 0.25
    - 0.2
    - 0.2
    link_inertia_kgm2:
    - - 0.064375
      - 0.064375
      - 0.00375
    - - 0.0335
      - 0.0335
      - 0.003
    - - 0.0335
      - 0.0335
      - 0.003
    hand_mass_kg: 0.1
    ee_mass_kg: 0.1
    joint_range_rad:
    - 2.9670597283903604
    - 1.8
    - 2.0943951023931953
    joint_velocity_limit_radps:
    - 1.5707963267948966
    - 1.5707963267948966
    - 2.0943951023931953
    torque_limit_Nm:
    - 100.0
    - 50.0
    - 30.0
    kp_Nmprad:
    - 960.0
    - 480.0
    - 240.0
    kd_Nmsprad:
    - 60.0
    - 20.0
    - 4.0
    velocity_filter_new: 0.274
    ik_min_radius_m: 0.3
    ik_max_radius_m: 1.25
    initial_joint_pos_rad: null
  primitives:
    home_xy_m:
    - 0.7
    - 0.0
    forward_xy_m:
    - 1.5
    - 0.0
    home_duration_s: 0.6
    forward_duration_s: 0.6
    commit: false
  reward:
    success_x_m: 1.5
    success_vx_mps: 0.1
    success_reward: 20.0
    contact_distance_m: 0.08
    contact_gain_per_mps: 0.2
    step_penalty: -0.1
  n_substeps: 20
  time_limit_s: 2.0
  substep_unroll: 1
  mjx_impl: planar
  planar_kernel: control_step
  warp_max_lanes: 8192
agent:
  encoder:
    n_per_variable: 10
    peak_rate_hz: 140.0
    width_factor: 1.0
    phase: 0.5
    velocity_range_mps: null
    stationary_velocity_range_mps: 1.0
    velocity_span: symmetric
  reservoir:
    n_neurons: 1020
    fan_in: 8
    max_multiplicity: 4
    connectivity: distinct
    inhibitory_fraction: 0.75
    dt_ms: 1.0
    tau_mem_ms: 20.0
    tau_syn_ms: 10.0
    tau_ahp_ms: 50.0
    refractory_ms: 2.0
    gain_ratio: 3.0
    weight_pA: 60.0
    dc_pA: 0.0
    threshold_pA: 1000.0
    reset_pA: 0.0
    feedback_gain: 2.0
    feedback_threshold_pA: 600.0
    feedback_norm_pA: 60.0
    ahp_jump_pA: 40.0
    mismatch_cv: 0.2
    noise_pA: 0.0
    preroll_windows: 0
    scan_unroll: 20
    window_form: auto
    input_product: weights
    compact_inputs: true
    model: adex
  readout:
    n_actions: 2
    filter_frames: 2.0
    init_std: 0.001
    learning_rate: 1.1375e-05
    gamma: 0.998
    trials_per_update: 2
    optimizer: sgd
    baseline_rate: 0.0
    mean_direction_damping: 0.0
    warmup_updates: 0
    lr_half_life_updates: 0.0
mlp:
  hidden:
  - 64
  - 64
  learning_rate: 0.001
  baseline_rate: 0.1
