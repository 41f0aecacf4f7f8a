"""The built-in optimizers side by side on one scenario: gap to the exact optimum and time per iteration.

    pip install -e '.[pyswarms]'
    python benchmarks/optimizers.py [--seeds 10] [--scenario three_obstacles] [--iterations N]

Each optimizer plans the scenario with the scenario's settings (100 particles, K = 8, at most
300 iterations; ``psoviz`` and ``paper`` may stop earlier on convergence), nothing recorded.
Runs are interleaved (for each seed, every optimizer once) so the machine's load falls on all
alike, after one untimed run of each. Reported per optimizer: the median gap to the exact
optimum over the collision-free runs, how many runs were collision-free, the median iteration
at which the global best was first collision-free, and the median milliseconds per iteration
(``Result.seconds / (iterations + 1)``: initialization and the final check included).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import psoviz
from psoviz.optimizers import BUILTIN_NAMES

ROOT = Path(__file__).resolve().parent.parent


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--scenario", default="three_obstacles")
    parser.add_argument("--iterations", type=int, help="override pso.iterations")
    parser.add_argument("--optimizers", default=",".join(BUILTIN_NAMES))
    args = parser.parse_args()
    scenario = psoviz.load_scenario(ROOT / "scenarios" / f"{args.scenario}.yaml").with_pso(iterations=args.iterations)
    names = args.optimizers.split(",")
    optimum = psoviz.optimum_for(scenario)
    for name in names:  # first-use costs (imports, caches) are no one's iterations
        psoviz.plan(scenario, seed=0, optimum=optimum, optimizer=name)
    runs: dict[str, list[psoviz.Result]] = {name: [] for name in names}
    for seed in range(args.seeds):
        for name in names:
            runs[name].append(psoviz.plan(scenario, seed=seed, optimum=optimum, optimizer=name))
    print(f"{args.scenario}, {scenario.pso.particles} particles, K = {scenario.pso.waypoints}, "
          f"at most {scenario.pso.iterations} iterations, seeds 0-{args.seeds - 1}, exact optimum "
          f"{optimum.length:.4f} ({optimum.method})")
    print(f"{'optimizer':16} {'median gap':>10} {'free':>6} {'first free':>10} {'iterations':>10} {'ms/iter':>8}")
    for name, results in runs.items():
        free = [r for r in results if r.collision_free]
        gap = np.median([r.gap_percent for r in free]) if free else float("nan")
        first = [r.first_feasible_iteration for r in results if r.first_feasible_iteration is not None]
        print(f"{name:16} {gap:>9.3f}% {len(free):>3}/{len(results):<2} "
              f"{np.median(first) if first else float('nan'):>10.0f} {np.median([r.iterations for r in results]):>10.0f} "
              f"{np.median([r.seconds / (r.iterations + 1) for r in results]) * 1e3:>8.3f}")


if __name__ == "__main__":
    main()
