"""psoviz beside pyswarms' GlobalBestPSO, on the same cost, settings and machine.

    pip install -e '.[bench]'
    python benchmarks/peer_pyswarms.py [--seeds 20]

Both optimizers minimize psoviz's path cost (length + collision and bounds
penalties) over K = 8 waypoints with 100 particles. pyswarms runs 200
iterations with w = 0.729, c1 = c2 = 1.49445 (its usual constriction setting),
psoviz its shipped defaults (at most 300 iterations). Reported: iterations per
second of each, their ratio, and the median gap to the exact optimum.

Both spend most of an iteration in that shared path cost, so a second table
times the optimizers' own work per iteration: the same loop on a trivial cost
(the sphere function), 100, 1,000 and 10,000 particles.

    python benchmarks/peer_pyswarms.py --scaling [--repeats 7]

Whole runs instead, by swarm size (three_obstacles, 200 iterations each, no early stop):
``psoviz.plan`` with the compiled iteration (move, path cost and bests in one kernel call), and
all in numpy (as before the kernels), against GlobalBestPSO on the same cost, once in numpy and
once compiled; runs interleaved, medians of ms per iteration, wall (the whole ``plan`` over its
iterations, as before) and CPU (the process's, from the first to the last iteration; pyswarms'
over its ``optimize``); the ratios are pyswarms' time over compiled psoviz's.
"""

from __future__ import annotations

import argparse
import logging
import os
import tempfile
import time
from pathlib import Path

import numpy as np

import psoviz
from psoviz import pso
from psoviz.cost import CostTerms, PathCost
from psoviz.geometry import CONTACT_TOLERANCE, path_collision_length, polyline_length

ROOT = Path(__file__).resolve().parent.parent
SCENARIOS = ("no_obstacle", "one_obstacle", "two_obstacles", "three_obstacles", "scattered", "big_grid",
             "narrow_gap", "trap", "rectangles")


def pyswarms_run(scenario: psoviz.Scenario, seed: int, iterations: int = 200) -> tuple[float, float, bool]:
    """(seconds per iteration, path length, collision-free) of one GlobalBestPSO run."""
    return _pyswarms(scenario, seed, iterations)[:3]


def _pyswarms(scenario: psoviz.Scenario, seed: int, iterations: int) -> tuple[float, float, bool, float]:
    """:func:`pyswarms_run` and the CPU seconds per iteration."""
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
    began, cpu = time.perf_counter(), time.process_time()
    _, best = optimizer.optimize(lambda x: cost(x.reshape(len(x), k, 2)).total, iters=iterations, verbose=False)
    seconds, cpu = (time.perf_counter() - began) / iterations, (time.process_time() - cpu) / iterations
    path = cost.paths(best.reshape(1, k, 2))[0]
    inside, outside = path_collision_length(path, scenario.obstacle_bounds(), box)
    return seconds, float(polyline_length(path)), inside <= CONTACT_TOLERANCE and outside <= CONTACT_TOLERANCE, cpu


class _Sphere:
    """A cost that costs nothing: what is left is the optimizer's own work."""

    def paths(self, positions: np.ndarray) -> np.ndarray:
        return positions

    def __call__(self, positions: np.ndarray) -> CostTerms:
        zero = np.zeros(len(positions))
        return CostTerms(length=(positions * positions).sum(axis=(1, 2)), collision=zero, bounds=zero,
                         collision_free=np.ones(len(zero), bool))


def core_only(particles: int, iterations: int = 200) -> tuple[float, float]:
    """Seconds per iteration of psoviz's step and of pyswarms' loop on the trivial cost."""
    import pyswarms

    scenario = psoviz.load_scenario(ROOT / "scenarios" / "three_obstacles.yaml").with_pso(
        particles=particles, patience=10**6
    )
    settings, box, cost = scenario.pso, scenario.free_box(), _Sphere()
    rng = np.random.default_rng(0)
    state = pso.initialize(settings, cost, box, scenario.start, scenario.goal, rng)
    began = time.perf_counter()
    for _ in range(iterations):
        state = pso.step(state, settings, cost, box, rng)
    ours = (time.perf_counter() - began) / iterations
    k = settings.waypoints
    np.random.seed(0)
    optimizer = pyswarms.single.GlobalBestPSO(
        n_particles=particles, dimensions=2 * k, options={"c1": 1.49445, "c2": 1.49445, "w": 0.729},
        bounds=(np.tile(box[:2], k), np.tile(box[2:], k)),
    )
    began = time.perf_counter()
    optimizer.optimize(lambda x: cost(x.reshape(len(x), k, 2)).total, iters=iterations, verbose=False)
    return ours, (time.perf_counter() - began) / iterations


def _numpy_only(on: bool) -> None:
    """Make psoviz's cost and move run in numpy although the kernels are loaded (or undo that)."""
    from psoviz.cost import continuous

    continuous.COMPILED_FROM = 10**30 if on else 0
    continuous._KERNELS = "not loaded" if on else "psoviz.cost._continuous_numba"
    pso._COST_KERNELS = continuous._KERNELS


class _CpuClock:
    """An observer noting the process's CPU time at the first and the last iteration."""

    def __init__(self) -> None:
        self.first = self.last = 0.0

    def __call__(self, state: pso.SwarmState) -> None:
        self.last = time.process_time()
        if state.iteration == 0:
            self.first = self.last


def scaling_row(particles: int, repeats: int, iterations: int = 200) -> list[list[float]]:
    """Median seconds per iteration, wall and CPU: psoviz compiled, psoviz numpy, pyswarms on the
    numpy, on the compiled cost."""
    scenario = psoviz.load_scenario(ROOT / "scenarios" / "three_obstacles.yaml").with_pso(
        particles=particles, iterations=iterations, patience=10**6)
    optimum = psoviz.optimum_for(scenario)
    wall: list[list[float]] = [[], [], [], []]
    cpu: list[list[float]] = [[], [], [], []]
    for seed in range(repeats):  # interleaved: the machine's load falls on all four alike
        for column, numpy_only in enumerate((False, True)):
            _numpy_only(numpy_only)
            clock = _CpuClock()
            r = psoviz.plan(scenario, seed=seed, observers=[clock], optimum=optimum)
            wall[column].append(r.seconds / (r.iterations + 1))
            cpu[column].append((clock.last - clock.first) / r.iterations)
            seconds, *_, cpu_seconds = _pyswarms(scenario, seed, iterations)
            wall[2 + (not numpy_only)].append(seconds)
            cpu[2 + (not numpy_only)].append(cpu_seconds)
    _numpy_only(False)
    return [[float(np.median(t)) for t in times] for times in (wall, cpu)]


def scaling(repeats: int) -> None:
    _numpy_only(False)
    psoviz.plan(psoviz.load_scenario(ROOT / "scenarios" / "three_obstacles.yaml"), seed=0)  # loads the kernels
    # The machine's load goes with the figures: on a shared machine they are slower and noisier,
    # the wall times more than the CPU times (each process's own), so both are given.
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores; {repeats} runs of each "
          f"({max(repeats // 2, 1)} at 10,000), interleaved, medians of ms per iteration, wall | CPU")
    print(f"{'particles':>10} {'psoviz ms':>10} {'psoviz ms':>10} {'pyswarms ms':>12} {'ratio':>7} "
          f"{'pyswarms ms':>12} {'ratio':>7}")
    print(f"{'':>10} {'(compiled)':>10} {'(numpy)':>10} {'(numpy cost)':>12} {'':>7} {'(compiled)':>12}")
    for particles in (100, 1000, 10_000):
        rows = scaling_row(particles, repeats if particles < 10_000 else max(repeats // 2, 1))
        for label, (ours, ours_numpy, numpy_cost, compiled_cost) in zip(("wall", "CPU"), rows):
            print(f"{particles if label == 'wall' else '':>10} {ours * 1e3:>10.3f} {ours_numpy * 1e3:>10.3f} "
                  f"{numpy_cost * 1e3:>12.3f} {numpy_cost / ours:>6.2f}x {compiled_cost * 1e3:>12.3f} "
                  f"{compiled_cost / ours:>6.2f}x  {label}", flush=True)
    print(f"load average {os.getloadavg()[0]:.1f} at the end")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--scaling", action="store_true", help="whole runs by swarm size (100 to 10,000)")
    parser.add_argument("--repeats", type=int, default=7, help="runs of each in --scaling (half at 10,000)")
    parser.add_argument("scenarios", nargs="*", default=SCENARIOS)
    args = parser.parse_args()
    logging.getLogger("pyswarms").setLevel(logging.ERROR)
    # pyswarms' reporter writes report.log into the working directory: not into the checkout.
    os.chdir(tempfile.mkdtemp(prefix="psoviz-peer-"))
    if args.scaling:
        scaling(args.repeats)
        return
    print(f"{'scenario':16} {'psoviz it/s':>11} {'pyswarms it/s':>13} {'speed ratio':>11} "
          f"{'psoviz gap':>10} {'pyswarms gap':>12} {'psoviz free':>11} {'pyswarms free':>13}")
    for name in args.scenarios:
        scenario = psoviz.load_scenario(ROOT / "scenarios" / f"{name}.yaml")
        optimum = psoviz.optimum_for(scenario)
        # One untimed run of each first: first-use costs (imports, caches) are no one's iterations.
        psoviz.plan(scenario, seed=0, optimum=optimum)
        pyswarms_run(scenario, 0)
        ours, theirs = [], []
        for seed in range(args.seeds):
            r = psoviz.plan(scenario, seed=seed, optimum=optimum)
            ours.append((r.seconds / (r.iterations + 1), r.path_length, r.collision_free))
            theirs.append(pyswarms_run(scenario, seed))

        def gap(rows, optimum=optimum):
            return np.median([(length / optimum.length - 1) * 100 if free else np.inf for _, length, free in rows])

        our_speed = 1 / np.median([t for t, _, _ in ours])
        their_speed = 1 / np.median([t for t, _, _ in theirs])
        print(f"{name:16} {our_speed:>11.0f} {their_speed:>13.0f} {our_speed / their_speed:>10.2f}x "
              f"{gap(ours):>9.2f}% {gap(theirs):>11.2f}% {sum(f for *_, f in ours):>8}/{args.seeds} "
              f"{sum(f for *_, f in theirs):>10}/{args.seeds}")

    print("\nThe optimizers' own work per iteration (trivial cost, best of 3):")
    print(f"{'particles':>10} {'psoviz ms':>10} {'pyswarms ms':>12} {'speed ratio':>12}")
    for particles in (100, 1000, 10_000):
        ours, theirs = (min(t) for t in zip(*(core_only(particles) for _ in range(3))))
        print(f"{particles:>10} {ours * 1e3:>10.3f} {theirs * 1e3:>12.3f} {theirs / ours:>11.2f}x")


if __name__ == "__main__":
    main()
