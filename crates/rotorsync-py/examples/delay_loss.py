"""A delay-and-loss study as a loop of run() calls (until `sweep` lands):
the paper's consensus team over links with a fixed latency and Bernoulli
loss, the OPI of Eq. (33) on a grid, drawn as a heatmap.

    python crates/rotorsync-py/examples/delay_loss.py [OUT.png]
"""

import sys
import tomllib
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import rotorsync as rs  # noqa: E402

ROOT = Path(__file__).resolve().parents[3]
out = Path(sys.argv[1] if len(sys.argv) > 1 else "delay_loss.png")

base = tomllib.loads((ROOT / "scenarios/paper/consensus.toml").read_text())
latencies = [0.0, 0.01, 0.02, 0.04, 0.08]  # s
losses = [0.0, 0.2, 0.4, 0.6, 0.8]
opi = np.full((len(losses), len(latencies)), np.nan)
for i, loss in enumerate(losses):
    for j, lat in enumerate(latencies):
        d = dict(base, network={"latency": lat, "loss": loss}, sim=dict(base["sim"], seed=1))
        res = rs.run(rs.Scenario.from_dict(d, name="delay_loss"), trace=False, raise_on_divergence=False)
        opi[i, j] = res.summary["metrics"]["opi"] if res.ok else np.nan
        print(f"loss {loss:.1f} latency {lat * 1e3:4.0f} ms: {res.status}, OPI {opi[i, j]:.4f}")

fig, ax = plt.subplots(figsize=(6.5, 5))
im = ax.imshow(opi, origin="lower", cmap="viridis", aspect="auto")
ax.set_xticks(range(len(latencies)), [f"{v * 1e3:g}" for v in latencies])
ax.set_yticks(range(len(losses)), [f"{v:g}" for v in losses])
ax.set_xlabel("latency [ms]"), ax.set_ylabel("loss probability")
for i in range(len(losses)):
    for j in range(len(latencies)):
        ax.text(j, i, "diverged" if np.isnan(opi[i, j]) else f"{opi[i, j]:.3f}",
                ha="center", va="center", color="w", fontsize=8)
fig.colorbar(im, label="OPI (Eq. 33)")
ax.set_title("consensus over imperfect links: OPI")
fig.tight_layout()
fig.savefig(out, dpi=110)
print("->", out)
