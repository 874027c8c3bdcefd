"""A delay-and-loss study with `sweep`: the study
scenarios/studies/latency_loss.toml (the paper's consensus team over links
with a constant latency and Bernoulli loss, uniform delay model, dt =
0.1 ms), run in one call with the CLI's rows; the median altitude
consensus time per cell drawn as a heatmap from `to_pandas()`, the diverged
cells marked, and the delay margin `check` predicts drawn beside them.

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

study = rs.Study.from_file(ROOT / "scenarios/studies/latency_loss.toml")
res = rs.sweep(study, progress=lambda p: print(f"  {p['done']}/{p['runs']} runs", end="\r"))
print(f"{res.runs} runs: {res.ok} ok, {res.diverged} diverged, success rate {res.success_rate:.0%}")

df = res.to_pandas()
cells = df.groupby(["network.loss", "network.latency"]).agg(
    time=("consensus.altitude.time", "median"),
    diverged=("status", lambda s: (s == "diverged").mean()),
)
losses = sorted(df["network.loss"].unique())
latencies = sorted(df["network.latency"].unique())
time = np.full((len(losses), len(latencies)), np.nan)
diverged = np.zeros_like(time)
for (loss, lat), row in cells.iterrows():
    i, j = losses.index(loss), latencies.index(lat)
    time[i, j], diverged[i, j] = row["time"], row["diverged"]

# The prediction: the base scenario with the study's overrides, analysed.
base = tomllib.loads((ROOT / "scenarios/paper/consensus.toml").read_text())
base["sim"].update(dt=1e-4, t_final=1.0)
base["network"] = {"delay_model": "uniform"}
margins = rs.check(rs.Scenario.from_dict(base))["graphs"][0]["delay_margins"]
binding = margins["binding"]
tau = margins["channels"][binding]["uniform"]["tau"]
sampled = margins["channels"][binding]["sampled"]
print(f"predicted: {binding} binds, uniform margin {tau * 1e3:.3f} ms, "
      f"{sampled['periods']} periods of {sampled['period'] * 1e3:g} ms tolerated")

fig, ax = plt.subplots(figsize=(7, 4.5))
cmap = plt.get_cmap("viridis").copy()
cmap.set_bad("#c8c8c8")  # diverged cells: grey
im = ax.imshow(np.ma.masked_where(diverged > 0, time), origin="lower", cmap=cmap, aspect="auto")
ax.set_xticks(range(len(latencies)), [f"{v * 1e3:g}" for v in latencies])
ax.set_yticks(range(len(losses)), [f"{v:g}" for v in losses])
ax.set_xlabel("latency [ms]")
ax.set_ylabel("loss probability")
for i in range(len(losses)):
    for j in range(len(latencies)):
        if diverged[i, j] > 0:
            ax.text(j, i, f"diverged\n{diverged[i, j]:.0%}", ha="center", va="center", fontsize=8)
        else:
            ax.text(j, i, f"{time[i, j] * 1e3:.1f} ms", ha="center", va="center", color="w", fontsize=8)
# The predicted margin: between the last latency below it and the next.
x = sum(1 for v in latencies if v <= tau) - 0.5
ax.axvline(x, color="r", lw=2, ls="--", label=f"predicted margin {tau * 1e3:.2f} ms ({binding})")
ax.legend(loc="upper left", fontsize=8)
fig.colorbar(im, label="altitude consensus time (median)", format=lambda v, _: f"{v * 1e3:.1f} ms")
ax.set_title("consensus over delayed, lossy links (uniform delay model)")
fig.tight_layout()
fig.savefig(out, dpi=110)
print("->", out)
