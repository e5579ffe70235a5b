"""Learners beside the paper's, on the sweep's conditions and seeds: a policy-gradient MLP on the
raw observations with the sweep's update schedule (`mlp.py`), rejax's PPO on the gymnax
environment (`ppo.py`), and what their commands share (`command.py`)."""
