"""Learners beside the paper's: a policy-gradient MLP on the raw observations (`mlp.py`), run on
the sweep's conditions, seeds and update schedule."""
