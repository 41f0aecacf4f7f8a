"""How fast ``psoviz diff`` compares two big MCAP recordings, and in how much memory.

    python benchmarks/bench_diff.py                      # 1000 particles x 1000 iterations
    python benchmarks/bench_diff.py --particles 200 --iterations 300

Records three_obstacles once with seed 0 and once with seed 1 (cached in --dir; about
0.5 GB each at the default size, ~20 s each to record), then diffs, each in a fresh
process so its peak memory is its own:

* identical: the seed-0 file against a byte copy of itself (psoviz runs are reproducible,
  so a re-run writes the same bytes): every message is byte-identical, nothing is decoded;
* different: seed 0 against seed 1: every message differs and is decoded and compared.

Prints wall time, throughput and peak resident memory (``ru_maxrss`` of the child), next
to the resident memory of a process that only imports psoviz, numpy and mcap.

    python benchmarks/bench_diff.py --sensitivity

measures instead what the default tolerances let through: the paper's four scenarios run
with c1 changed by a factor (1 + delta), from one ulp up, and diffed against the unchanged
run. For each delta it prints the largest relative difference anywhere in the recording
(beyond atol, i.e. what rtol would have to exceed to hide it) and whether the default
tolerances call the recordings equal. docs/regression-testing.md quotes this table.
"""

from __future__ import annotations

import argparse
import json
import math
import shutil
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

_CHILD = r"""
import json, resource, sys, time
import numpy, mcap.reader, psoviz.formats
if sys.argv[1] == "-":
    print(json.dumps({"seconds": 0.0, "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
    raise SystemExit
began = time.perf_counter()
report = psoviz.formats.diff_recordings(sys.argv[1], sys.argv[2])
seconds = time.perf_counter() - began
print(json.dumps({"seconds": seconds, "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
                  "equal": report.equal, "first": report.first.describe() if report.first else None,
                  "messages": report.messages_compared, "identical": report.messages_identical}))
"""


def record(path: Path, particles: int, iterations: int, seed: int) -> float:
    import psoviz
    from psoviz.formats.mcap.recorder import McapRecorder

    scenario = psoviz.load_scenario(ROOT / "scenarios" / "three_obstacles.yaml").with_pso(
        particles=particles, iterations=iterations, seed=seed, patience=10**9,  # run every iteration
    )
    began = time.perf_counter()
    psoviz.plan(scenario, observers=[McapRecorder(path)])
    return time.perf_counter() - began


def child(a: str, b: str) -> dict:
    out = subprocess.run([sys.executable, "-c", _CHILD, a, b], capture_output=True, text=True, check=True)
    return json.loads(out.stdout)


def sensitivity(directory: Path) -> None:
    import numpy as np

    import psoviz
    from psoviz.formats import diff_recordings
    from psoviz.formats.compare import DEFAULT_ATOL, DEFAULT_RTOL
    from psoviz.testing import GOLDEN_SCENARIOS, record_mcap

    directory.mkdir(parents=True, exist_ok=True)
    decades = [0.0] + [10.0 ** e for e in range(-16, 0)]
    print(f"c1 * (1 + delta) against c1, 30 particles, the four paper scenarios; "
          f"defaults rtol={DEFAULT_RTOL:g}, atol={DEFAULT_ATOL:g}")
    print(f"  {'delta':>8} {'iterations':>10}  {'rtol needed (atol default)':>26}  {'max abs diff':>12}  "
          f"{'largest rel diff (where)':52} {'defaults':>9}")
    for iterations in (60, 300):
        bases = {}
        for name in GOLDEN_SCENARIOS:
            scenario = psoviz.load_scenario(ROOT / "scenarios" / f"{name}.yaml").with_pso(particles=30, iterations=iterations)
            bases[name] = (scenario, directory / f"{name}-{iterations}.mcap")
            record_mcap(scenario, bases[name][1])
        for delta in ("1 ulp", 1e-15, 1e-14, 1e-13, 1e-12, 1e-11, 1e-10):
            worst_abs, worst_rel, where, needed, equal = 0.0, 0.0, "", 0.0, 0
            for name, (scenario, base) in bases.items():
                c1 = scenario.pso.c1
                c1 = float(np.nextafter(c1, 2 * c1)) if delta == "1 ulp" else c1 * (1 + delta)
                changed = directory / f"{name}-{iterations}-changed.mcap"
                record_mcap(scenario.with_pso(c1=c1), changed)
                exact = diff_recordings(base, changed, rtol=0.0, atol=0.0)
                for key, stats in exact.fields.items():
                    if stats.max_abs is not None:
                        worst_abs = max(worst_abs, stats.max_abs)
                        if stats.max_rel > worst_rel:
                            worst_rel, where = stats.max_rel, f"{name}: {key}"
                # the smallest decade of rtol that, with the default atol, calls the two equal
                low, high = 0, len(decades)  # equal is monotonic in rtol: bisect the decades
                while low < high:
                    middle = (low + high) // 2
                    if diff_recordings(base, changed, rtol=decades[middle], atol=DEFAULT_ATOL).equal:
                        high = middle
                    else:
                        low = middle + 1
                passing = decades[low] if low < len(decades) else math.inf  # none of the decades did
                needed = max(needed, passing)
                equal += diff_recordings(base, changed).equal
            label = delta if isinstance(delta, str) else f"{delta:g}"
            shown = f"> {decades[-1]:.0e}" if math.isinf(needed) else f"{needed:.0e}"
            print(f"  {label:>8} {iterations:>10}  {shown:>26}  {worst_abs:>12.2g}  "
                  f"{f'{worst_rel:.2g} ({where})':52} {equal}/4 equal")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--particles", type=int, default=1000)
    parser.add_argument("--iterations", type=int, default=1000)
    parser.add_argument("--dir", type=Path, default=Path("/tmp/psoviz-bench-diff"), help="cache of the recordings")
    parser.add_argument("--sensitivity", action="store_true", help="what the default tolerances let through")
    args = parser.parse_args()
    if args.sensitivity:
        sensitivity(args.dir / "sensitivity")
        return
    args.dir.mkdir(parents=True, exist_ok=True)
    stem = f"three_obstacles-{args.particles}x{args.iterations}"
    a, b, copy = (args.dir / f"{stem}-seed{s}.mcap" for s in ("0", "1", "0-copy"))
    for path, seed in ((a, 0), (b, 1)):
        if not path.exists():
            seconds = record(path, args.particles, args.iterations, seed)
            print(f"recorded {path.name} in {seconds:.1f} s")
    if not copy.exists() or copy.stat().st_size != a.stat().st_size:
        shutil.copyfile(a, copy)
    size = a.stat().st_size / 1e6
    print(f"{args.particles} particles x {args.iterations} iterations: {size:.0f} MB per file")
    baseline = child("-", "-")["peak_mb"]
    print(f"  {'baseline (imports only)':26} {'':>8} {'':>10} peak RSS {baseline:6.0f} MB")
    for label, (x, y) in (("identical (byte copy)", (a, copy)), ("different (seed 0 vs 1)", (a, b))):
        r = child(str(x), str(y))
        rate = 2 * size / r["seconds"]
        print(f"  {label:26} {r['seconds']:6.2f} s {rate:6.0f} MB/s peak RSS {r['peak_mb']:6.0f} MB  "
              f"equal={r['equal']} messages={r['messages']} byte-identical={r['identical']}")
        if r["first"]:
            print(f"    first divergence: {r['first']}")


if __name__ == "__main__":
    main()
