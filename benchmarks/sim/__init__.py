"""Simulator checks run by hand in the project venv (`python -m benchmarks.sim.<name>`), not by `make bench`.

`replay_vs_metadrive`: fidelity against MetaDrive 0.4.3 on the real files, recorded in
results/sim/replay_vs_metadrive.json; `step_speed`: a quick `core.step` throughput check. They write
records under results/sim/ only when run; nothing imports them.
"""
