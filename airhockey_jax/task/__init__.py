"""The task: the air-hockey environment (`env.py`: reset, one 50 Hz control step, Eq. 2's reward,
the episode's end) and its two motion primitives (`primitives.py`: home and forward as
task-space splines turned into joint commands), on the table's physics (`physics/`)."""
