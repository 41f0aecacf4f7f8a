"""How the exact optimum scales with the number of obstacles: psoviz.visibility vs the numpy oracle.

    python benchmarks/optimum_scaling.py                 # 10 / 100 / 1,000 / 10,000 obstacles
    python benchmarks/optimum_scaling.py --sizes 10 100 300 1000 --repeats 7

Worlds: random axis-aligned rectangles from a seeded numpy Generator (seed = obstacles), sides
uniform in [1, 6] rounded to 0.1 (so some touch), centres uniform; 200 x 200 up to 1,000
obstacles, then grown to keep 1,000's density (10,000: 632 x 632). Start (1, 1), goal at the
opposite corner; rectangles covering either are dropped.

Each size runs in a fresh process (so that its peak RSS is its own), after one untimed call on a
tiny world (numba's cached code loaded, or compiled on a cold cache). Columns: new seconds
(median of --repeats, or one run for sizes above --one-off, marked *), peak RSS growth over the
warmed-up process, the numpy oracle's seconds (reference.visibility_optimum; median of 3, only up
to --old-max obstacles), and |old - new| of the optimum. The oracle lets a path run along the world
border where an obstacle is flush with it, which the new code does not: a difference there is the
oracle's bug (the "flush" column says whether any obstacle touches the border).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import time
from types import SimpleNamespace

import numpy as np


def world(obstacles: int, kind: str = "random"):
    if kind == "sparse":  # small obstacles, ~1 % (1,000) to ~10 % (10,000) of the 200 x 200 world
        rng = np.random.default_rng(obstacles)
        centres = rng.uniform(0, 200.0, (obstacles, 2))
        sizes = rng.uniform(0.2, 1.0, (obstacles, 2))
        rects = np.concatenate([centres - sizes / 2, centres + sizes / 2], axis=1).round(1)
        return _free_ends(rects, 200.0)
    if kind == "lattice":  # unit cells, 30 % of a square world of integer side
        side = float(np.ceil(np.sqrt(obstacles / 0.3)))
        rng = np.random.default_rng(obstacles)
        cells = np.argwhere(rng.random((int(side), int(side))) < 0.3).astype(float)
        return _free_ends(np.concatenate([cells, cells + 1], axis=1), side)
    side = 200.0 if obstacles <= 1000 else float(np.ceil(200.0 * np.sqrt(obstacles / 1000)))
    rng = np.random.default_rng(obstacles)
    centres = rng.uniform(0, side, (obstacles, 2))
    sizes = rng.uniform(1, 6, (obstacles, 2))
    rects = np.concatenate([centres - sizes / 2, centres + sizes / 2], axis=1).round(1)
    return _free_ends(rects, side)


def _free_ends(rects, side):
    start, goal = (1.0, 1.0), (side - 1.0, side - 1.0)
    def covers(p):
        return (rects[:, 0] <= p[0]) & (p[0] <= rects[:, 2]) & (rects[:, 1] <= p[1]) & (p[1] <= rects[:, 3])

    rects = rects[~covers(start) & ~covers(goal)]
    return rects, np.array([0.0, 0.0, side, side]), start, goal


def _peak_rss_mib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # Linux: KiB


def measure(obstacles: int, repeats: int, old: bool, kind: str = "random") -> dict:
    """In this process: the timings of one size."""
    from psoviz import reference
    from psoviz.visibility import shortest_path

    shortest_path(np.array([[2.0, 2.0, 3.0, 3.0]]), np.array([0, 0, 5.0, 5.0]), (1, 1), (4, 4))
    rects, box, start, goal = world(obstacles, kind)
    base = _peak_rss_mib()
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        length, path = shortest_path(rects, box, start, goal)
        times.append(time.perf_counter() - t)
    out = {
        "obstacles": len(rects), "side": box[2], "new_s": statistics.median(times), "repeats": repeats,
        "rss_mib": max(_peak_rss_mib() - base, 0.0), "length": length, "bends": max(len(path) - 2, 0),
        "flush": bool(np.any((rects[:, :2] <= box[:2]) | (rects[:, 2:] >= box[2:]))),
    }
    if old:
        scenario = SimpleNamespace(obstacle_bounds=lambda inflated=True: rects, free_box=lambda: box,
                                   start=start, goal=goal)
        old_times = []
        for _ in range(3):
            t = time.perf_counter()
            old_length = reference.visibility_optimum(scenario).length
            old_times.append(time.perf_counter() - t)
        out["old_s"] = statistics.median(old_times)
        out["diff"] = abs(old_length - length) if np.isfinite(length) or np.isfinite(old_length) else 0.0
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[10, 100, 1000, 10000])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--one-off", type=int, default=1000, help="above this many obstacles: one run")
    parser.add_argument("--old-max", type=int, default=300, help="run the numpy oracle up to this size")
    parser.add_argument("--world", choices=["random", "sparse", "lattice"], default="random",
                        help="random (default, above), sparse: sides 0.2-1 in 200 x 200 (long sight "
                        "lines, many visible pairs), lattice: unit cells at 30 %% (collinear corners)")
    parser.add_argument("--child", type=int, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child is not None:
        repeats = 1 if args.child > args.one_off else args.repeats
        print(json.dumps(measure(args.child, repeats, args.child <= args.old_max, args.world)))
        return
    env = dict(os.environ, RERUN_TELEMETRY_ENABLED="false")
    print(f"{'obstacles':>9} {'world':>7} {'new s':>9} {'peak RSS':>9} {'old s':>8} {'|old-new|':>10} "
          f"{'flush':>5} {'optimum':>9} {'bends':>5}")
    for size in args.sizes:
        cmd = [sys.executable, __file__, "--child", str(size), "--repeats", str(args.repeats),
               "--one-off", str(args.one_off), "--old-max", str(args.old_max), "--world", args.world]
        r = json.loads(subprocess.run(cmd, capture_output=True, text=True, check=True, env=env).stdout)
        mark = "*" if r["repeats"] == 1 else " "
        old = f"{r['old_s']:8.3f}" if "old_s" in r else f"{'-':>8}"
        diff = f"{r['diff']:10.1e}" if "diff" in r else f"{'-':>10}"
        print(f"{r['obstacles']:>9} {r['side']:>3.0f}x{r['side']:<3.0f} {r['new_s']:8.3f}{mark} "
              f"{r['rss_mib']:6.1f} MiB {old} {diff} {str(r['flush']):>5} {r['length']:9.3f} {r['bends']:>5}")
    print(f"new s: median of {args.repeats} runs; * one run. old s: median of 3. "
          "peak RSS: growth of the process's maximum resident set during the runs.")


if __name__ == "__main__":
    main()
