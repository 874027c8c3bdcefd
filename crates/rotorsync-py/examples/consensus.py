"""The paper's consensus experiment (Section 4.1, Figures 8-11) from
Python: run it, read the trace as numpy arrays, and plot each channel of
the three agents with matplotlib.

    python crates/rotorsync-py/examples/consensus.py [OUT.png]
"""

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import rotorsync as rs  # noqa: E402

ROOT = Path(__file__).resolve().parents[3]
out = Path(sys.argv[1] if len(sys.argv) > 1 else "consensus.png")

res = rs.run(ROOT / "scenarios/paper/consensus.toml")
print(res)
print("OPI (Eq. 33):", res.summary["metrics"]["opi"])

t = res["t"]
fig, axes = plt.subplots(2, 2, figsize=(10, 7), sharex=True)
for ax, (col, label) in zip(
    axes.flat,
    [("x", "x [m]"), ("y", "y [m]"), ("altitude", "altitude [m]"), ("psi", "ψ [rad]")],
):
    for agent in res.summary["agents"]:
        ax.plot(t, res[f"{agent}.{col}"], label=agent)
    ax.set_ylabel(label)
    ax.grid(alpha=0.3)
for ax in axes[1]:
    ax.set_xlabel("t [s]")
axes[0, 0].legend()
fig.suptitle(f"{res.summary['scenario']}: consensus of L, F1, F2 (OPI {res.summary['metrics']['opi']:.4f})")
fig.tight_layout()
fig.savefig(out, dpi=110)
print("->", out)
