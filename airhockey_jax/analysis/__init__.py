"""Reading a run: its statistics, tables and figures (`results.py`), a finished run read back
(`saved.py`), the per-experiment report (`report.py`), figures and videos (`viz.py`) and one
trained agent exported and replayed (`export.py`)."""
