"""Record a PSO loop of your own with psoviz: a plain global-best PSO, written out in full.

    python examples/own_pso_loop.py [OUT]     # OUT.rrd and OUT.mcap (default: runs/own_pso_loop)
    psoviz info runs/own_pso_loop.mcap
    psoviz view runs/own_pso_loop.rrd

Only the recording is psoviz's: the world comes from the scenario, the loop is yours.
See docs/own-loop.md for what each argument of ``rec.log`` means and what may be left out.
"""

import sys
from pathlib import Path

import numpy as np

import psoviz

ROOT = Path(__file__).resolve().parent.parent
out = sys.argv[1] if len(sys.argv) > 1 else "runs/own_pso_loop"
scenario = psoviz.load_scenario(ROOT / "scenarios" / "three_obstacles.yaml")
cost = psoviz.cost.make_cost(scenario)  # your own objective would do: pass its values as costs=

particles, waypoints, iterations = 40, 4, 150
rng = np.random.default_rng(7)
low, high = np.zeros(2), np.array([scenario.width, scenario.height])
x = rng.uniform(low, high, (particles, waypoints, 2))  # each particle: the waypoints between start and goal
v = np.zeros_like(x)
pbest, pbest_cost = x.copy(), np.full(particles, np.inf)

with psoviz.Recording(scenario, out) as rec:
    for it in range(iterations):
        f = cost(x).total
        better = f < pbest_cost
        pbest[better], pbest_cost[better] = x[better], f[better]
        gbest = pbest[np.argmin(pbest_cost)]
        w = 0.9 - 0.5 * it / (iterations - 1)  # linearly decreasing inertia
        rec.log(iteration=it, positions=x, velocities=v, costs=f, pbest_positions=pbest,
                pbest_costs=pbest_cost, inertia=w, improved=float(better.sum()))  # any number: a time series
        r1, r2 = rng.random(x.shape), rng.random(x.shape)
        v = w * v + 1.5 * r1 * (pbest - x) + 1.5 * r2 * (gbest - x)
        v = np.clip(v, -0.2 * high, 0.2 * high)
        x = np.clip(x + v, low, high)

result = rec.result
print(f"path length {result.path_length:.4f}, optimum {result.optimal_length:.4f}, gap {result.gap_percent:.2f} %, "
      f"collision-free {'yes' if result.collision_free else 'no'}")
print("recorded:", ", ".join(str(f) for f in rec.files))
