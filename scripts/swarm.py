#!/usr/bin/env python3
"""Writes a swarm scenario for the multi-core figures of docs/performance.md.

    scripts/swarm.py swarm N T_FINAL > swarm.toml   # leader + N-1 followers
    scripts/swarm.py solo N T_FINAL > solo.toml     # leader, 1 follower, N-2 solo

`swarm`: each follower receives from 1-2 random earlier agents (seeded), starts
within +-0.5 m (the issue's measurement). `solo`: a leader, one follower and
N-2 agents flying the leader cascade outside the team (role = "solo"): the
per-agent stepping work with one pair of team metrics.
"""
import random
import sys

kind, n, t_final = sys.argv[1], int(sys.argv[2]), float(sys.argv[3])
r = random.Random(7)
out = [f'name = "{kind}_{n}"', "[sim]", "dt = 0.001", f"t_final = {t_final}", ""]
out += ['[[agents]]', 'id = "L"', "initial = { altitude = 1.0 }", "[agents.controller]",
        'kind = "leader"', "[agents.controller.references]",
        'altitude = "1 + 0.5*u(t-0.05)"', 'x = "0.5*u(t-0.1)"', ""]
edges = []
for k in range(1, n):
    x, y, h = r.uniform(-0.5, 0.5), r.uniform(-0.5, 0.5), 1.0 + r.uniform(-0.5, 0.5)
    if kind == "swarm" or k == 1:
        out += ["[[agents]]", f'id = "F{k}"', f"initial = {{ x = {x}, y = {y}, altitude = {h} }}",
                "[agents.controller]", 'kind = "follower"', ""]
        src = {r.randrange(k)} | ({r.randrange(k)} if k > 1 and r.random() < 0.5 else set())
        edges += [(("L" if f == 0 else f"F{f}"), f"F{k}") for f in sorted(src)]
    else:
        out += ["[[agents]]", f'id = "S{k}"', 'role = "solo"',
                f"initial = {{ x = {x}, y = {y}, altitude = {h} }}", "[agents.controller]",
                'kind = "leader"', "[agents.controller.references]",
                'altitude = "1 + 0.5*u(t-0.05)"', f'x = "{x}"', f'y = "{y}"', ""]
out += ["[graph]", "edges = ["] + [f'  {{ from = "{a}", to = "{b}" }},' for a, b in edges] + ["]"]
print("\n".join(out))
