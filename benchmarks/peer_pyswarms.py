"""psoviz beside pyswarms' GlobalBestPSO, on the same cost, settings and machine.

    pip install -e '.[bench]'
    python benchmarks/peer_pyswarms.py [--seeds 20]

Both optimizers minimize psoviz's path cost (length + collision and bounds
penalties) over K = 8 waypoints with 100 particles. pyswarms runs 200
iterations with w = 0.729, c1 = c2 = 1.49445 (its usual constriction setting),
psoviz its shipped defaults (at most 300 iterations). Reported: iterations per
second of each, their ratio, and the median gap to the exact optimum.
"""

from __future__ import annotations

import argparse
import logging
import time
from pathlib import Path

import numpy as np

import psoviz
from psoviz.cost import PathCost
from psoviz.geometry import CONTACT_TOLERANCE, path_collision_length, polyline_length

ROOT = Path(__file__).resolve().parent.parent
SCENARIOS = ("no_obstacle", "one_obstacle", "two_obstacles", "three_obstacles", "scattered", "big_grid",
             "narrow_gap", "trap", "rectangles")


def pyswarms_run(scenario: psoviz.Scenario, seed: int, iterations: int = 200) -> tuple[float, float, bool]:
    """(seconds per iteration, path length, collision-free) of one GlobalBestPSO run."""
    import pyswarms

    cost = PathCost(scenario)
    k = scenario.pso.waypoints
    box = scenario.free_box()
    lower, upper = np.tile(box[:2], k), np.tile(box[2:], k)
    # pyswarms draws from numpy's global RNG: the only way to seed it.
    np.random.seed(seed)
    optimizer = pyswarms.single.GlobalBestPSO(
        n_particles=scenario.pso.particles, dimensions=2 * k,
        options={"c1": 1.49445, "c2": 1.49445, "w": 0.729}, bounds=(lower, upper),
    )
    began = time.perf_counter()
    _, best = optimizer.optimize(lambda x: cost(x.reshape(len(x), k, 2)).total, iters=iterations, verbose=False)
    seconds = (time.perf_counter() - began) / iterations
    path = cost.paths(best.reshape(1, k, 2))[0]
    inside, outside = path_collision_length(path, scenario.obstacle_bounds(), box)
    return seconds, float(polyline_length(path)), inside <= CONTACT_TOLERANCE and outside <= CONTACT_TOLERANCE


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("scenarios", nargs="*", default=SCENARIOS)
    args = parser.parse_args()
    logging.getLogger("pyswarms").setLevel(logging.ERROR)
    print(f"{'scenario':16} {'psoviz it/s':>11} {'pyswarms it/s':>13} {'speed ratio':>11} "
          f"{'psoviz gap':>10} {'pyswarms gap':>12} {'psoviz free':>11} {'pyswarms free':>13}")
    for name in args.scenarios:
        scenario = psoviz.load_scenario(ROOT / "scenarios" / f"{name}.yaml")
        optimum = psoviz.optimum_for(scenario)
        ours, theirs = [], []
        for seed in range(args.seeds):
            r = psoviz.plan(scenario, seed=seed, optimum=optimum)
            ours.append((r.seconds / (r.iterations + 1), r.path_length, r.collision_free))
            theirs.append(pyswarms_run(scenario, seed))

        def gap(rows):
            return np.median([(length / optimum.length - 1) * 100 if free else np.inf for _, length, free in rows])

        our_speed = 1 / np.median([t for t, _, _ in ours])
        their_speed = 1 / np.median([t for t, _, _ in theirs])
        print(f"{name:16} {our_speed:>11.0f} {their_speed:>13.0f} {our_speed / their_speed:>10.2f}x "
              f"{gap(ours):>9.2f}% {gap(theirs):>11.2f}% {sum(f for *_, f in ours):>8}/{args.seeds} "
              f"{sum(f for *_, f in theirs):>10}/{args.seeds}")


if __name__ == "__main__":
    main()
