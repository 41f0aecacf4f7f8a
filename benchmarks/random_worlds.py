"""The shipped defaults on worlds nobody tuned for: seeded random rectangles, random start and goal.

    python benchmarks/random_worlds.py                 # 40 worlds x 3 seeds
    python benchmarks/random_worlds.py --worlds 100 --seeds 5 --world-seed 7

Each world: 10x10 to 40x30, 4 to 30 rectangles (integer or fractional corners, some overlapping,
some flush with the border), start and goal drawn in free space; worlds whose goal cannot be
reached are drawn again. Prints collision-free runs, the median / 90th percentile / worst gap to
the exact optimum, the share of runs within 1 % of it, and the worst worlds. Asserts nothing.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import psoviz
from psoviz.scenario_yaml import parse_scenario


def random_world(rng: np.random.Generator, index: int) -> psoviz.Scenario:
    """One world, a pure function of the generator's state."""
    while True:
        width, height = int(rng.integers(10, 41)), int(rng.integers(10, 31))
        count = int(rng.integers(4, 31))
        integer = rng.random() < 0.5
        lo = rng.uniform(0, [width, height], (count, 2))
        size = rng.uniform(0.5, np.maximum(2.0, np.array([width, height]) / 4), (count, 2))
        if integer:
            lo, size = np.floor(lo), np.maximum(np.round(size), 1.0)
        flush = rng.random(count) < 0.2  # some walls flush with the left or bottom border
        lo[flush, rng.integers(0, 2)] = 0.0
        hi = np.minimum(lo + size, [width, height])
        obstacles = [{"center": ((a + b) / 2).round(6).tolist(), "size": (b - a).round(6).tolist()}
                     for a, b in zip(lo, hi) if np.all(b - a > 0)]
        start, goal = rng.uniform(0.2, [width - 0.2, height - 0.2], (2, 2)).round(3).tolist()
        data = {"name": f"world{index}", "grid": [width, height], "start": start, "goal": goal,
                "obstacles": obstacles}
        try:
            scenario = parse_scenario(data, source=f"world{index}")
        except psoviz.ScenarioError:  # start or goal inside an obstacle: draw again
            continue
        if psoviz.optimum_for(scenario).reachable:
            return scenario


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--worlds", type=int, default=40)
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--world-seed", type=int, default=2026)
    args = parser.parse_args()
    rng = np.random.default_rng(args.world_seed)
    gaps, free, rows = [], 0, []
    began = time.perf_counter()
    for index in range(args.worlds):
        scenario = random_world(rng, index)
        optimum = psoviz.optimum_for(scenario)
        for seed in range(args.seeds):
            result = psoviz.plan(scenario, seed=seed, optimum=optimum)
            free += result.collision_free
            gap = result.gap_percent if result.collision_free else float("inf")
            gaps.append(gap)
            rows.append((gap, scenario.name, seed, len(scenario.obstacles), scenario.width, scenario.height))
    gaps_array = np.array(gaps)
    runs = len(gaps)
    print(f"{args.worlds} worlds x {args.seeds} seeds (world seed {args.world_seed}), shipped defaults, "
          f"{time.perf_counter() - began:.0f} s")
    print(f"  collision-free   {free}/{runs}")
    print(f"  median gap       {np.median(gaps_array):.3f} %")
    print(f"  90th percentile  {np.percentile(gaps_array, 90):.3f} %")
    print(f"  worst gap        {gaps_array.max():.3f} %")
    print(f"  within 1 %       {np.mean(gaps_array <= 1.0) * 100:.1f} % of runs")
    print("  worst runs:")
    for gap, name, seed, count, w, h in sorted(rows, reverse=True)[:5]:
        print(f"    {name} seed {seed}: {gap:.3f} % ({count} obstacles, {w:g} x {h:g})")


if __name__ == "__main__":
    main()
