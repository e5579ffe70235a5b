# The paper's conditions (docs/facts.md §4), declared once. Experiments (conf/experiment/*.yaml)
# and the command line list them by name; `{like: NAME, ...}` starts from one and overrides
# fields, and a full mapping declares a new one in place.
#   condition: the puck's start distribution (robot frame): start x uniform in
#     [x_m - x_window_m / 2, x_m + x_window_m / 2] m, start y uniform in
#     [y_m - y_window_m / 2, y_m + y_window_m / 2] m (y_window_m: 0 unless given), speed uniform in
#     [speed_min_mps, speed_max_mps] m/s along heading_deg (0 = +x, away from the robot;
#     -90 = toward -y); panel: the paper's Fig. 2c panel.
#   paper: the paper's figure: success (the level), episodes (by which it is reached; null for an
#     asymptote) and text (the paper's words).
# The paper gives no start for the moving pucks, no speed for the constant lateral launch and no
# axis for the 0.10 m window: (1.0, 0.45) m toward -y, 1.2 m/s and x are ours (docs/model.md).
stationary:
  condition: {x_m: 1.0, y_m: 0.0, x_window_m: 0.0, speed_min_mps: 0.0, speed_max_mps: 0.0, heading_deg: -90.0, panel: task generalization}
  paper: {success: 1.00, episodes: 200, text: "100 % within 200 trials"}
lateral_constant:
  condition: {x_m: 1.0, y_m: 0.45, x_window_m: 0.0, speed_min_mps: 1.2, speed_max_mps: 1.2, heading_deg: -90.0, panel: task generalization}
  paper: {success: 1.00, episodes: 1000, text: "100 % after 1000 episodes"}
speed_1.0-1.5:
  condition: {x_m: 1.0, y_m: 0.45, x_window_m: 0.0, speed_min_mps: 1.0, speed_max_mps: 1.5, heading_deg: -90.0, panel: task generalization}
  paper: {success: 0.96, episodes: 1500, text: "above 96 % after 1500 episodes"}
speed_1.0-1.5_window_0.10:
  condition: {x_m: 1.0, y_m: 0.45, x_window_m: 0.10, speed_min_mps: 1.0, speed_max_mps: 1.5, heading_deg: -90.0, panel: task generalization}
  paper: {success: 0.98, episodes: 1300, text: "above 98 % after 1300 episodes"}
speed_0.7-0.9:
  condition: {x_m: 1.0, y_m: 0.45, x_window_m: 0.0, speed_min_mps: 0.7, speed_max_mps: 0.9, heading_deg: -90.0, panel: encoding range}
  paper: {success: 0.97, episodes: 150, text: "above 97 % within about 150 episodes"}
speed_0.7-1.2:
  condition: {x_m: 1.0, y_m: 0.45, x_window_m: 0.0, speed_min_mps: 0.7, speed_max_mps: 1.2, heading_deg: -90.0, panel: encoding range}
  paper: {success: 0.97, episodes: 700, text: "about 700 episodes to reach about 97 %"}
speed_0.7-1.5:
  condition: {x_m: 1.0, y_m: 0.45, x_window_m: 0.0, speed_min_mps: 0.7, speed_max_mps: 1.5, heading_deg: -90.0, panel: encoding range}
  paper: {success: 0.93, episodes: null, text: "asymptote about 93 %"}
speed_0.5-2.0:
  condition: {x_m: 1.0, y_m: 0.45, x_window_m: 0.0, speed_min_mps: 0.5, speed_max_mps: 2.0, heading_deg: -90.0, panel: encoding range}
  paper: {success: 0.86, episodes: null, text: "about 86 %"}
