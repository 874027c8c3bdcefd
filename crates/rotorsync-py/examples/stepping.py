"""Driving a Simulation step by step from Python: the leader is sent to a
new waypoint every 3 s (its references changed between steps), the
followers keep consensus; the states are read as a numpy array as the run
goes.

    python crates/rotorsync-py/examples/stepping.py [OUT.png]
"""

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import rotorsync as rs  # noqa: E402

ROOT = Path(__file__).resolve().parents[3]
out = Path(sys.argv[1] if len(sys.argv) > 1 else "stepping.png")

sc = rs.Scenario.from_file(ROOT / "scenarios/paper/consensus.toml")
# Longer than the paper's 10 s: four waypoints.
d = {
    "name": "waypoints",
    "sim": {"dt": sc.dt, "t_final": 12.0, "record_every": 0.01},
    "agents": [
        {"id": "L", "initial": {"x": 0.001, "y": 0.001, "altitude": 0.001},
         "controller": {"kind": "leader", "references": {"altitude": "1"}}},
        {"id": "F1", "initial": {"x": 0.5, "y": 0.5, "altitude": 0.8},
         "controller": {"kind": "follower"}},
        {"id": "F2", "initial": {"x": -0.5, "y": -0.5, "altitude": 0.4},
         "controller": {"kind": "follower"}},
    ],
    "graph": {"edges": [{"from": "L", "to": "F1"}, {"from": "L", "to": "F2"},
                        {"from": "F1", "to": "F2"}, {"from": "F2", "to": "F1"}]},
}
sim = rs.Simulation(d, trace=True)
waypoints = [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)]
positions = []  # (t, states) sampled every 0.1 s from Python
for k, (x, y) in enumerate(waypoints):
    sim.set_references(x=x, y=y)
    end = 3.0 * (k + 1)
    while sim.time < end - 1e-9 and sim.advance_to(min(sim.time + 0.1, end)):
        positions.append((sim.time, sim.states[:, :2].copy()))
res = sim.finish()
print(res)

fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4.8))
for agent in sim.ids:
    a.plot(res[f"{agent}.x"], res[f"{agent}.y"], label=agent)
a.plot(*zip(*waypoints), "k*", ms=12, label="waypoints")
a.set_xlabel("x [m]"), a.set_ylabel("y [m]"), a.set_aspect("equal"), a.legend(), a.grid(alpha=0.3)
a.set_title("top view")
t = res["t"]
b.plot(t, res["L.x_ref"], "k--", lw=1, label="L.x_ref (set from Python)")
b.plot(t, res["L.y_ref"], "k:", lw=1, label="L.y_ref")
for agent in sim.ids:
    b.plot(t, res[f"{agent}.x"], label=f"{agent}.x")
ts = np.array([p[0] for p in positions])
b.plot(ts, [p[1][1, 0] for p in positions], "o", ms=2, label="F1.x read by Python")
b.set_xlabel("t [s]"), b.set_ylabel("x [m]"), b.legend(fontsize=8), b.grid(alpha=0.3)
b.set_title("references changed between steps")
fig.tight_layout()
fig.savefig(out, dpi=110)
print("->", out)
