# airhockey_jax run configuration (Hydra). The defaults are the dataclasses' own
# (airhockey_jax/config.py: every key, its unit in its name, its meaning beside it), stored in
# Hydra's ConfigStore as `run_defaults` (airhockey_jax/running/experiment.py); experiments live in
# conf/experiment/ and conditions in conf/conditions.yaml. The code rejects unknown keys and bad
# values before anything is compiled; a run writes its resolved tree to RUN_DIR/config.yaml.
# The default is a small job that finishes on a laptop CPU.
defaults:
  - run_defaults
  - _self_

hydra:
  run:
    dir: outputs/${name}   # rerunning with the same directory resumes from its last checkpoint
  job:
    chdir: false
