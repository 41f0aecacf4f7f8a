"""The shipped defaults on worlds nobody tuned for: seeded random rectangles, random start and goal.

    python benchmarks/random_worlds.py                 # the tuning set and the held-out set, 40 worlds x 3 seeds each
    python benchmarks/random_worlds.py --sets 2026     # one set
    python benchmarks/random_worlds.py --worlds 100 --seeds 5 --sets 7 11

Each world: 10x10 to 40x30, 4 to 30 rectangles (integer or fractional corners, some overlapping,
some flush with the border), start and goal drawn in free space; worlds whose goal cannot be
reached are drawn again. A set is named by its world seed; the planner's seeds are 0, 1, 2 on
the tuning set (2026) and 10, 11, 12 on the held-out set (31337), which nobody looked at while
tuning. Prints per set: collision-free runs, the median / 90th percentile / worst gap to the
exact optimum, the share of runs within 1 % of it, the median seconds per run, and the worst
runs with what went wrong:

* ``infeasible``: no collision-free path found;
* ``other way round``: collision-free, but on another side of some obstacle than the optimum;
* ``not refined``: the optimum's way round, not pulled tight;
* ``pinch``: the optimum threads a point where obstacles touch (a passage of zero width, legal
  for the visibility graph, out of reach of a continuous optimizer but by chance); the figures
  are also given without such worlds.

Asserts nothing.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import dataclass

import numpy as np

import psoviz
from psoviz.scenario_yaml import parse_scenario

TUNING, HELD_OUT = 2026, 31337
PLANNER_SEEDS = {TUNING: (0, 1, 2), HELD_OUT: (10, 11, 12)}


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


def _winding(loop: np.ndarray, point: np.ndarray) -> int:
    """How many times the closed polygon ``loop`` winds around ``point``."""
    angles = np.arctan2(*(loop - point).T[::-1])
    turns = np.diff(np.concatenate([angles, angles[:1]]))
    return int(round(((turns + np.pi) % (2 * np.pi) - np.pi).sum() / (2 * np.pi)))


def same_way_round(path: np.ndarray, optimum: np.ndarray, scenario: psoviz.Scenario) -> bool:
    """Whether ``path`` passes every obstacle on the optimum's side (no obstacle inside the loop they close)."""
    loop = np.concatenate([path, optimum[::-1][1:-1]])
    return all(_winding(loop, np.array(o.center)) == 0 for o in scenario.obstacles)


def threads_a_pinch(optimum: np.ndarray, scenario: psoviz.Scenario) -> bool:
    """Whether a bend of the optimum is a point where the free space around it falls apart in two or more arcs."""
    rects = scenario.obstacle_bounds()
    directions = np.array([[np.cos(a), np.sin(a)] for a in np.linspace(0, 2 * np.pi, 16, endpoint=False)])
    for bend in optimum[1:-1]:
        probes = bend + 1e-6 * directions
        outside = (probes[:, 0] < 0) | (probes[:, 0] > scenario.width) | (probes[:, 1] < 0) | (probes[:, 1] > scenario.height)
        inside = [np.any((rects[:, 0] < x) & (x < rects[:, 2]) & (rects[:, 1] < y) & (y < rects[:, 3])) for x, y in probes]
        blocked = outside | np.array(inside)
        arcs = np.count_nonzero(~blocked & np.roll(blocked, 1))  # a free probe after a blocked one
        if arcs >= 2:
            return True
    return False


@dataclass
class Run:
    world: str
    seed: int
    gap: float  # inf when not collision-free
    seconds: float
    verdict: str
    pinch: bool
    obstacles: int
    size: tuple[float, float]


def measure(world_seed: int, worlds: int, seeds: tuple[int, ...]) -> list[Run]:
    rng = np.random.default_rng(world_seed)
    runs = []
    for index in range(worlds):
        scenario = random_world(rng, index)
        optimum = psoviz.optimum_for(scenario)
        pinch = threads_a_pinch(optimum.path, scenario)
        for seed in seeds:
            result = psoviz.plan(scenario, seed=seed, optimum=optimum)
            gap = result.gap_percent if result.collision_free else float("inf")
            if not result.collision_free:
                verdict = "infeasible"
            elif gap <= 1.0:
                verdict = "ok"
            elif not same_way_round(result.path, optimum.path, scenario):
                verdict = "other way round"
            else:
                verdict = "not refined"
            runs.append(Run(scenario.name, seed, gap, result.seconds, verdict, pinch, len(scenario.obstacles),
                            (scenario.width, scenario.height)))
    return runs


def summary(runs: list[Run]) -> str:
    gaps = np.array([r.gap for r in runs])
    free = int(np.isfinite(gaps).sum())
    return (f"{free}/{len(runs)} collision-free, median {np.median(gaps):.3f} %, p90 {np.percentile(gaps, 90):.3f} %, "
            f"worst {gaps.max():.3f} %, within 1 % {np.mean(gaps <= 1.0) * 100:.1f} %")


def report(world_seed: int, runs: list[Run], worlds: int, seeds: tuple[int, ...], seconds: float) -> None:
    kind = {TUNING: "tuning set", HELD_OUT: "held-out set"}.get(world_seed, "set")
    print(f"{kind} {world_seed}: {worlds} worlds x seeds {', '.join(map(str, seeds))}, shipped defaults, "
          f"{seconds:.0f} s, median {np.median([r.seconds for r in runs]):.3f} s per run")
    print(f"  all worlds       {summary(runs)}")
    clear = [r for r in runs if not r.pinch]
    pinched = len({r.world for r in runs if r.pinch})
    if pinched:
        print(f"  without pinches  {summary(clear)} ({pinched} worlds whose optimum threads a zero-width passage left out)")
    verdicts = {v: sum(r.verdict == v for r in runs) for v in ("infeasible", "other way round", "not refined")}
    print("  above 1 %        " + ", ".join(f"{v} {n}" for v, n in verdicts.items()))
    print("  worst runs:")
    for r in sorted(runs, key=lambda r: -r.gap)[:6]:
        print(f"    {r.world} seed {r.seed}: {r.gap:.3f} % {r.verdict}{', pinch' if r.pinch else ''} "
              f"({r.obstacles} obstacles, {r.size[0]:g} x {r.size[1]:g})")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--worlds", type=int, default=40)
    parser.add_argument("--seeds", type=int, default=3, help="planner seeds per world")
    parser.add_argument("--sets", type=int, nargs="+", default=[TUNING, HELD_OUT], metavar="WORLD_SEED")
    args = parser.parse_args()
    print(f"psoviz {psoviz.__version__} from {psoviz.__file__}")
    for world_seed in args.sets:
        first = PLANNER_SEEDS.get(world_seed, (0,))[0]
        seeds = tuple(range(first, first + args.seeds))
        began = time.perf_counter()
        runs = measure(world_seed, args.worlds, seeds)
        report(world_seed, runs, args.worlds, seeds, time.perf_counter() - began)


if __name__ == "__main__":
    main()
