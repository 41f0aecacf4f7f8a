"""Solution quality over seeds: collision-free rate and gap to the exact optimum.

    python benchmarks/quality.py                      # every shipped scenario, 20 seeds
    python benchmarks/quality.py trap big_grid --seeds 5 --set velocity_clamp=0.1

Prints one row per scenario: runs collision-free, runs at the optimum (gap below
1e-7 %; in cells mode the optimum is the grid's), median and worst gap, the median
iteration count; the targets of the core issue are checked in the last column (paper environments: 20/20 collision-free and median gap <= 0.1 %;
stress scenarios: >= 90 % collision-free and median gap <= 2 %).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

import psoviz

ROOT = Path(__file__).resolve().parent.parent
PAPER = ("no_obstacle", "one_obstacle", "two_obstacles", "three_obstacles")


def parse_override(text: str) -> tuple[str, object]:
    key, value = text.split("=", 1)
    field = psoviz.PSOSettings.__dataclass_fields__[key]
    kind = type(field.default)
    return key, (value.lower() in ("1", "true", "yes")) if kind is bool else kind(value)


def measure(name: str, seeds: range, overrides: dict) -> dict:
    scenario = psoviz.load_scenario(ROOT / "scenarios" / f"{name}.yaml").with_pso(**overrides)
    optimum = psoviz.optimum_for(scenario)
    began = time.perf_counter()
    results = [psoviz.plan(scenario, seed=s, optimum=optimum) for s in seeds]
    seconds = (time.perf_counter() - began) / len(results)
    gaps = np.array([r.gap_percent if r.collision_free else np.inf for r in results])
    free = sum(r.collision_free for r in results)
    return {
        "name": name, "free": free, "runs": len(results), "at_optimum": int(np.sum(gaps < 1e-7)), "median": float(np.median(gaps)),
        "worst": float(np.max(gaps)), "optimum": optimum.length, "seconds": seconds,
        "iterations": float(np.median([r.iterations for r in results])),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("scenarios", nargs="*")
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a pso setting")
    args = parser.parse_args()
    names = args.scenarios or sorted(p.stem for p in (ROOT / "scenarios").glob("*.yaml"))
    overrides = dict(parse_override(t) for t in args.set)
    print(f"{'scenario':18} {'free':>7} {'at opt':>6} {'median gap':>11} {'worst gap':>10} {'optimum':>9} {'iters':>6} {'s/run':>6}  target")
    for name in names:
        row = measure(name, range(args.seeds), overrides)
        if name in PAPER:
            met = row["free"] == row["runs"] and row["median"] <= 0.1
        else:
            met = row["free"] >= 0.9 * row["runs"] and row["median"] <= 2.0
        print(
            f"{name:18} {row['free']:>3}/{row['runs']:<3} {row['at_optimum']:>6} {row['median']:>10.3f}% {row['worst']:>9.3f}% "
            f"{row['optimum']:>9.3f} {row['iterations']:>6.0f} {row['seconds']:>6.2f}  {'met' if met else 'NOT MET'}"
        )


if __name__ == "__main__":
    main()
