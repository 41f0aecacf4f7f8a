"""PSO core throughput: iterations per second and cost evaluations per second.

    python benchmarks/core_speed.py            # the full table (a few minutes on 2 cores)
    python benchmarks/core_speed.py --quick    # fewer repetitions
    python benchmarks/core_speed.py --median   # median ms per iteration at 100 particles (A/B of a change)

No recorders: this is the bare ``psoviz.plan`` loop. Worlds are 100 x 100 with
3 or 30 obstacles of 4 x 4 at fixed pseudo-random places (seed 1). Cost evaluations
are timed on waypoints drawn uniformly over the world (a spread-out swarm: the costly
case for the collision terms), the growth table on 30-iteration runs.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import psoviz
from psoviz.cost import PathCost


def world(obstacles: int, particles: int, waypoints: int, iterations: int) -> psoviz.Scenario:
    rng = np.random.default_rng(1)
    centres = rng.uniform(10, 90, size=(obstacles, 2)).round(1)
    return psoviz.parse_scenario({
        "name": f"speed-{obstacles}", "grid": 100, "start": [0.5, 0.5], "goal": [99.5, 99.5],
        "obstacles": [{"center": c.tolist(), "size": [4, 4]} for c in centres],
        # patience = iterations: every run does all its iterations
        "pso": {"particles": particles, "waypoints": waypoints, "iterations": iterations,
                "patience": iterations},
    })


def iterations_per_second(scenario: psoviz.Scenario, repeats: int) -> float:
    optimum = psoviz.optimum_for(scenario)
    best = float("inf")
    for seed in range(repeats):
        began = time.perf_counter()
        result = psoviz.plan(scenario, seed=seed, optimum=optimum)
        best = min(best, (time.perf_counter() - began) / (result.iterations + 1))
    return 1.0 / best


def evaluations_per_second(scenario: psoviz.Scenario, repeats: int) -> float:
    cost = PathCost(scenario)
    rng = np.random.default_rng(0)
    positions = rng.uniform(0, 100, size=(scenario.pso.particles, scenario.pso.waypoints, 2))
    best = float("inf")
    for _ in range(repeats):
        began = time.perf_counter()
        cost(positions)
        best = min(best, time.perf_counter() - began)
    return scenario.pso.particles / best


def median_milliseconds(obstacles: int, runs: int = 21) -> float:
    """Median over seeds of the wall time per iteration of 300-iteration runs at 100 particles."""
    scenario = world(obstacles, 100, 8, 300)
    optimum = psoviz.optimum_for(scenario)
    psoviz.plan(scenario, seed=0, optimum=optimum)  # untimed: first-use costs
    times = []
    for seed in range(runs):
        began = time.perf_counter()
        result = psoviz.plan(scenario, seed=seed, optimum=optimum)
        times.append((time.perf_counter() - began) / (result.iterations + 1))
    return 1000 * float(np.median(times))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--median", action="store_true")
    args = parser.parse_args()
    if args.median:
        for obstacles in (3, 30):
            print(f"100 particles, K = 8, {obstacles:>2} obstacles: median {median_milliseconds(obstacles):.4f} ms/iteration")
        return
    repeats = 1 if args.quick else 3

    print("Iterations per second (K = 8, best of runs):")
    print(f"{'particles':>10} {'obstacles':>10} {'iter/s':>10} {'particle-evals/s':>18}")
    for particles, iterations in ((100, 300), (1_000, 100), (10_000, 20)):
        for obstacles in (3, 30):
            s = world(obstacles, particles, 8, iterations)
            print(f"{particles:>10} {obstacles:>10} {iterations_per_second(s, repeats):>10.1f} "
                  f"{evaluations_per_second(s, 5):>18,.0f}")

    print("\nHow the cost of one iteration grows (1,000 particles unless varied):")
    print(f"{'particles':>10} {'waypoints':>10} {'obstacles':>10} {'ms/iteration':>13}")
    base = dict(obstacles=3, particles=1_000, waypoints=8)
    variations = [dict(base)]
    variations += [dict(base, particles=n) for n in (100, 3_000, 10_000)]
    variations += [dict(base, waypoints=k) for k in (4, 16, 32)]
    variations += [dict(base, obstacles=m) for m in (10, 30, 100)]
    for v in variations:
        s = world(v["obstacles"], v["particles"], v["waypoints"], 30)
        print(f"{v['particles']:>10} {v['waypoints']:>10} {v['obstacles']:>10} "
              f"{1000 / iterations_per_second(s, repeats):>13.2f}")


if __name__ == "__main__":
    main()
