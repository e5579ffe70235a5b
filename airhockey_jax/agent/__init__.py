"""The agent: population encoder (`encoder.py`), DYNAP-SE-like reservoir (`reservoir.py`) and
the e-prop readout (`readout.py`), composed into one control step by `agent.Agent`."""
