"""Running a run: the Hydra composition (`experiment.py`, with the named conditions and the
paper's targets of `catalogue.py`), the lanes and their compiled programs (`runner.py`), the
run directory's guarantees (`rundir.py`), checkpoints (`checkpoint.py`) and live curves
(`logger.py`). The entry point that drives them is `airhockey_jax.sweep`."""
