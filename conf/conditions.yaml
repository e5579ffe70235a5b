# The paper's conditions (docs/facts.md §4), declared once. Experiments (conf/experiment/*.yaml)
# and the command line list them by name; `{like: NAME, ...}` starts from one and overrides
# fields, and a full mapping declares a new one in place.
#   condition: the puck's start distribution (robot frame): start x uniform in
#     [x_m - x_window_m / 2, x_m + x_window_m / 2] m, start y uniform in
#     [y_m - y_window_m / 2, y_m + y_window_m / 2] m (y_window_m: 0 unless given), speed uniform in
#     [speed_min_mps, speed_max_mps] m/s, or uniform over the set speeds_mps where one is given,
#     along heading_deg (0 = +x, away from the robot; 90 = toward +y); panel: the paper's Fig. 2c
#     panel.
#   paper: the paper's figure: success (the level), episodes (by which it is reached; null for an
#     asymptote) and text (the paper's words).
# The moving pucks start where the first author's experiment code starts them: table frame
# (-0.6, -0.3) m, robot frame (0.91, -0.30) m, moving along +y toward the centre line, no spin
# (event-driven-robotics/air_hockey_challenge, air_hockey_challenge/environments/planar/defend.py,
# setup(), commit aa2ce1d); the constant lateral launch at 1.2 m/s as at commit a4824d6.
# The code shows no window axis, no range draw and no stationary start: the paper's ranges are
# drawn uniformly (its "v in [a, b]"), the 0.10 m window lies along x (the distance from the
# robot; `_window_0.10_y` lies along the puck's path) and the stationary puck sits at (1.0, 0.0)
# m, the paper's "1.0 m distant from the robot" (docs/model.md row 6).
stationary:
  condition: {x_m: 1.0, y_m: 0.0, x_window_m: 0.0, speed_min_mps: 0.0, speed_max_mps: 0.0, heading_deg: -90.0, panel: task generalization}
  paper: {success: 1.00, episodes: 200, text: "100 % within 200 trials"}
lateral_constant:
  condition: {x_m: 0.91, y_m: -0.30, x_window_m: 0.0, speed_min_mps: 1.2, speed_max_mps: 1.2, heading_deg: 90.0, panel: task generalization}
  paper: {success: 1.00, episodes: 1000, text: "100 % after 1000 episodes"}
speed_1.0-1.5:
  condition: {x_m: 0.91, y_m: -0.30, x_window_m: 0.0, speed_min_mps: 1.0, speed_max_mps: 1.5, heading_deg: 90.0, panel: task generalization}
  paper: {success: 0.96, episodes: 1500, text: "above 96 % after 1500 episodes"}
speed_1.0-1.5_window_0.10:
  condition: {x_m: 0.91, y_m: -0.30, x_window_m: 0.10, speed_min_mps: 1.0, speed_max_mps: 1.5, heading_deg: 90.0, panel: task generalization}
  paper: {success: 0.98, episodes: 1300, text: "above 98 % after 1300 episodes"}
speed_0.7-0.9:
  condition: {x_m: 0.91, y_m: -0.30, x_window_m: 0.0, speed_min_mps: 0.7, speed_max_mps: 0.9, heading_deg: 90.0, panel: encoding range}
  paper: {success: 0.97, episodes: 150, text: "above 97 % within about 150 episodes"}
speed_0.7-1.2:
  condition: {x_m: 0.91, y_m: -0.30, x_window_m: 0.0, speed_min_mps: 0.7, speed_max_mps: 1.2, heading_deg: 90.0, panel: encoding range}
  paper: {success: 0.97, episodes: 700, text: "about 700 episodes to reach about 97 %"}
speed_0.7-1.5:
  condition: {x_m: 0.91, y_m: -0.30, x_window_m: 0.0, speed_min_mps: 0.7, speed_max_mps: 1.5, heading_deg: 90.0, panel: encoding range}
  paper: {success: 0.93, episodes: null, text: "asymptote about 93 %"}
speed_0.5-2.0:
  condition: {x_m: 0.91, y_m: -0.30, x_window_m: 0.0, speed_min_mps: 0.5, speed_max_mps: 2.0, heading_deg: 90.0, panel: encoding range}
  paper: {success: 0.86, episodes: null, text: "about 86 %"}
# The authors' speed set (commit aa2ce1d: 0.9, 1.0, 1.1, 1.2, 1.4 or 1.5 m/s, each equally likely),
# beside the paper's [1.0, 1.5] range; and the window along the puck's path.
speed_set_0.9-1.5:
  condition: {x_m: 0.91, y_m: -0.30, x_window_m: 0.0, speed_min_mps: 0.9, speed_max_mps: 1.5, speeds_mps: [0.9, 1.0, 1.1, 1.2, 1.4, 1.5], heading_deg: 90.0, panel: task generalization}
  paper: {success: 0.96, episodes: 1500, text: "above 96 % after 1500 episodes (the paper's [1.0, 1.5] m/s)"}
speed_1.0-1.5_window_0.10_y:
  condition: {x_m: 0.91, y_m: -0.30, x_window_m: 0.0, y_window_m: 0.10, speed_min_mps: 1.0, speed_max_mps: 1.5, heading_deg: 90.0, panel: task generalization}
  paper: {success: 0.98, episodes: 1300, text: "above 98 % after 1300 episodes"}
# The earlier start, (1.0, 0.45) m toward -y, for rerunning runs made with it
# (conf/experiment/paper_start_0.45.yaml).
lateral_constant_start_0.45:
  condition: {x_m: 1.0, y_m: 0.45, x_window_m: 0.0, speed_min_mps: 1.2, speed_max_mps: 1.2, heading_deg: -90.0, panel: task generalization}
  paper: {success: 1.00, episodes: 1000, text: "100 % after 1000 episodes"}
speed_1.0-1.5_start_0.45:
  condition: {x_m: 1.0, y_m: 0.45, x_window_m: 0.0, speed_min_mps: 1.0, speed_max_mps: 1.5, heading_deg: -90.0, panel: task generalization}
  paper: {success: 0.96, episodes: 1500, text: "above 96 % after 1500 episodes"}
speed_1.0-1.5_window_0.10_start_0.45:
  condition: {x_m: 1.0, y_m: 0.45, x_window_m: 0.10, speed_min_mps: 1.0, speed_max_mps: 1.5, heading_deg: -90.0, panel: task generalization}
  paper: {success: 0.98, episodes: 1300, text: "above 98 % after 1300 episodes"}
speed_0.7-0.9_start_0.45:
  condition: {x_m: 1.0, y_m: 0.45, x_window_m: 0.0, speed_min_mps: 0.7, speed_max_mps: 0.9, heading_deg: -90.0, panel: encoding range}
  paper: {success: 0.97, episodes: 150, text: "above 97 % within about 150 episodes"}
speed_0.7-1.2_start_0.45:
  condition: {x_m: 1.0, y_m: 0.45, x_window_m: 0.0, speed_min_mps: 0.7, speed_max_mps: 1.2, heading_deg: -90.0, panel: encoding range}
  paper: {success: 0.97, episodes: 700, text: "about 700 episodes to reach about 97 %"}
speed_0.7-1.5_start_0.45:
  condition: {x_m: 1.0, y_m: 0.45, x_window_m: 0.0, speed_min_mps: 0.7, speed_max_mps: 1.5, heading_deg: -90.0, panel: encoding range}
  paper: {success: 0.93, episodes: null, text: "asymptote about 93 %"}
speed_0.5-2.0_start_0.45:
  condition: {x_m: 1.0, y_m: 0.45, x_window_m: 0.0, speed_min_mps: 0.5, speed_max_mps: 2.0, heading_deg: -90.0, panel: encoding range}
  paper: {success: 0.86, episodes: null, text: "about 86 %"}
