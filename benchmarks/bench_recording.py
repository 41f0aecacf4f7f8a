"""What recording costs, per particle-iteration: .rrd alone, .mcap alone and both, beside the bare run.

    python benchmarks/bench_recording.py                # 100 x 300, 1,000 x 1,000, 10,000 x 100
    python benchmarks/bench_recording.py --quick        # 100 x 300 only
    python benchmarks/bench_recording.py --sizes 1000x1000 --repeats 5
    python benchmarks/bench_recording.py --end-to-end 5   # the whole `psoviz run`, with and without

The target (issue #10, section 4): both recorders together cost at most 1.5 us per
particle-iteration at 1,000 x 1,000, and memory stays flat over a run. Prints figures and the
verdict; asserts nothing.

A particle-iteration is one particle in one recorded iteration: particles x (iterations + 1),
iteration 0 included. Variants: ``bare`` (no recorder), ``rerun`` (.rrd only), ``mcap`` (.mcap
only), ``both`` (what ``psoviz run`` writes), the recorders ``psoviz run`` builds
(:func:`psoviz.formats.build_recorders`), each file written for real to a temporary directory.

How the recorders' cost is measured, two ways:

* **attributed** (the figure the target is judged on): every observer call (open, each write,
  close) is timed, wall and the calling thread's CPU; the CPU of every other thread of the process
  during the run (Rerun's batcher, encoder and file writer, psoviz's pipe drain) is added to the
  CPU. Wall is the time ``plan`` spent inside the recorders, close's final flush included. This
  does not depend on how fast the bare run happened to be.
* **minus bare**: the median time of the whole ``plan`` call with the recorders minus the median
  of the bare runs; on a shared machine this difference is noisier.

Each size runs ``--repeats`` rounds; a round is one fresh process per variant, in a rotated
order, so variants interleave and each process's peak RSS is that variant's own. Every process
first pays the one-off imports (rerun, pyarrow, mcap, protobuf, the Foxglove schemas) and a tiny
recorded run; those are printed once, on their own line, and left out of the figures. Figures
are medians over the rounds.

Memory: the RSS before the run, the peak growth over it (``VmHWM``, reset through
``/proc/self/clear_refs`` just before), that growth minus the bare run's (what the recorders
hold; large bare runs load the compiled kernels, ~100 MB, inside ``plan``), and "late growth":
the highest RSS sampled in the second half of the iterations minus the highest of the first half
(near 0 when memory is flat: the history is streamed in blocks, not held; a block of the .rrd
recorder is up to 32 MB, so its figure moves by up to that much with where the sends fall).

The optimum (visibility graph) is computed once per process and passed to every run: it is the
same work with or without recorders.
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
os.environ.setdefault("CI", "1")  # rerun 0.41: the only switch that keeps analytics off

SCENARIO = ROOT / "scenarios" / "three_obstacles.yaml"
VARIANTS = ("bare", "rerun", "mcap", "both")  # "both" is what `psoviz run` records
SIZES = ((100, 300), (1000, 1000), (10000, 100))
TARGET_SIZE = (1000, 1000)
TARGET_US = 1.5  # both recorders, CPU and wall, per particle-iteration at TARGET_SIZE


def scenario(particles: int, iterations: int, waypoints: int = 8):
    import psoviz

    # patience past the limit: every run does all its iterations, so sizes and times compare
    return psoviz.load_scenario(SCENARIO).with_pso(
        particles=particles, iterations=iterations, waypoints=waypoints, patience=iterations + 1
    )


# --- memory ---------------------------------------------------------------------------


def _status_kb(field: str) -> int:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith(field + ":"):
                return int(line.split()[1])
    raise RuntimeError(f"no {field} in /proc/self/status")


def _reset_peak() -> None:
    """Reset the RSS high-water mark (Linux >= 4.0)."""
    with open("/proc/self/clear_refs", "w") as f:
        f.write("5")


# --- one run ---------------------------------------------------------------------------


class Timed:
    """An observer that forwards to ``inner`` and adds up the time spent in it."""

    def __init__(self, inner: Any, clock: dict[str, float]):
        self.inner, self.clock = inner, clock

    def _call(self, method: str, arg: Any) -> None:
        wall, cpu = time.perf_counter(), time.thread_time()
        try:
            getattr(self.inner, method)(arg)
        finally:
            self.clock["wall"] += time.perf_counter() - wall
            self.clock["cpu"] += time.thread_time() - cpu

    def open(self, run: Any) -> None:
        self._call("open", run)

    def write(self, state: Any) -> None:
        self._call("write", state)

    def close(self, result: Any) -> None:
        self._call("close", result)


class RssSampler:
    """An observer that samples the RSS every ``every`` iterations (outside the timed calls)."""

    def __init__(self, iterations: int):
        self.every, self.half = max(1, iterations // 50), iterations // 2
        self.first = self.second = 0

    def open(self, run: Any) -> None:
        pass

    def write(self, state: Any) -> None:
        if state.iteration % self.every == 0:
            kb = _status_kb("VmRSS")
            if state.iteration < self.half:
                self.first = max(self.first, kb)
            else:
                self.second = max(self.second, kb)

    def close(self, result: Any) -> None:
        pass


def recorders(variant: str, directory: Path) -> list:
    """The observers of a variant, built the way `psoviz run` builds them."""
    from psoviz.formats import build_recorders

    if variant == "bare":
        return []
    if variant.startswith("mcap/"):  # a chunk compression other than the default
        from psoviz.formats.mcap.recorder import McapRecorder

        return [McapRecorder(directory / f"{variant.replace('/', '-')}.mcap", compression=variant.split("/")[1])]
    return build_recorders(directory, variant, rrd=variant in ("rerun", "both"), mcap=variant in ("mcap", "both"))


def run_once(variant: str, s, optimum, directory: Path) -> dict:
    """One timed plan() with the recorders of ``variant``; files stay in ``directory``."""
    import psoviz

    clock = {"wall": 0.0, "cpu": 0.0}
    sampler = RssSampler(s.pso.iterations)
    observers = [Timed(r, clock) for r in recorders(variant, directory)] + [sampler]
    gc.collect()
    rss_before = _status_kb("VmRSS")
    _reset_peak()
    wall, cpu, main = time.perf_counter(), time.process_time(), time.thread_time()
    result = psoviz.plan(s, optimum=optimum, observers=observers)
    wall, cpu, main = time.perf_counter() - wall, time.process_time() - cpu, time.thread_time() - main
    files = {p.suffix[1:]: p.stat().st_size for p in directory.glob(f"{variant.replace('/', '-')}.*")}
    return {
        "variant": variant, "wall": wall, "cpu": cpu, "iterations": result.iterations, "files": files,
        "recorder_wall": clock["wall"], "recorder_cpu": clock["cpu"] + (cpu - main),  # + other threads
        "rss_before_mb": rss_before / 1024, "peak_growth_mb": (_status_kb("VmHWM") - rss_before) / 1024,
        "late_growth_mb": (sampler.second - sampler.first) / 1024,
    }


def warm_up(directory: Path) -> dict:
    """Import the recorders' libraries and run each recorder once on a tiny scenario."""
    out = {}
    began = time.perf_counter()
    import rerun  # noqa: F401
    import pyarrow  # noqa: F401

    out["import rerun + pyarrow"] = time.perf_counter() - began
    began = time.perf_counter()
    from psoviz.formats.mcap.encode import Encoders

    Encoders.load()  # mcap, protobuf, foxglove schemas, descriptor pool
    out["import mcap + protobuf + foxglove schemas"] = time.perf_counter() - began
    import psoviz

    tiny = scenario(10, 5)
    optimum = psoviz.optimum_for(tiny)
    began = time.perf_counter()
    run_once("both", tiny, optimum, directory)
    out["first tiny recording (both), after the imports"] = time.perf_counter() - began
    for path in directory.iterdir():
        path.unlink()
    return out


def child(particles: int, iterations: int, variant: str) -> dict:
    import psoviz

    with tempfile.TemporaryDirectory(prefix="psoviz-bench-") as tmp:
        directory = Path(tmp)
        warm = warm_up(directory)
        s = scenario(particles, iterations)
        run = run_once(variant, s, psoviz.optimum_for(s), directory)
    return {"warm_up": warm, "run": run}


def spawn(particles: int, iterations: int, variant: str) -> dict:
    args = [sys.executable, __file__, "--child", json.dumps([particles, iterations, variant])]
    done = subprocess.run(args, capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f"benchmark child failed:\n{done.stderr}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def measure(particles: int, iterations: int, repeats: int, variants: tuple[str, ...]) -> tuple[list[dict], dict]:
    """``repeats`` rounds of one fresh process per variant, the order rotated each round."""
    runs, warm = [], {}
    for r in range(repeats):
        order = variants[r % len(variants):] + variants[: r % len(variants)]
        for variant in order:
            done = spawn(particles, iterations, variant)
            runs.append(done["run"])
            warm = warm or done["warm_up"]
    return runs, warm


def end_to_end(repeats: int) -> None:
    """Warm ``psoviz run scenarios/three_obstacles.yaml`` wall, with each recorder and without (#10 section 1).

    Whole processes, as a user runs them (start-up imports included), the four variants
    interleaved; medians. The differences are what the recorders add end to end: their imports
    (rerun + pyarrow, mcap + protobuf + the Foxglove schemas), opening, every write, closing.
    """
    flags = {"bare": ["--no-rrd", "--no-mcap"], "rerun": ["--no-mcap"], "mcap": ["--no-rrd"], "both": []}
    cli = [sys.executable, "-m", "psoviz", "run", str(SCENARIO)]
    walls: dict[str, list[float]] = {v: [] for v in VARIANTS}
    with tempfile.TemporaryDirectory(prefix="psoviz-bench-") as tmp:
        subprocess.run(cli + ["--out", tmp], capture_output=True, check=True)  # warm: caches, page cache
        for r in range(repeats):
            for variant in VARIANTS[r % 4:] + VARIANTS[: r % 4]:
                began = time.perf_counter()
                subprocess.run(cli + flags[variant] + ["--out", tmp], capture_output=True, check=True)
                walls[variant].append(time.perf_counter() - began)
    median = {v: statistics.median(w) for v, w in walls.items()}
    print(f"psoviz run scenarios/three_obstacles.yaml (100 x 300, warm), wall, medians of {repeats} interleaved:")
    for variant in VARIANTS:
        print(f"  {variant:6s} {median[variant]:6.2f} s  (+{median[variant] - median['bare']:.2f} s over bare)"
              f"  all: {', '.join(f'{w:.2f}' for w in walls[variant])}")
    print(f"  target: both < 1.5 s -> {'met' if median['both'] < 1.5 else 'NOT met'}")


# --- report ----------------------------------------------------------------------------


def summarize(runs: list[dict], particles: int, variants: tuple[str, ...]) -> dict[str, dict]:
    median = statistics.median
    out: dict[str, dict] = {}
    for variant in variants:
        mine = [r for r in runs if r["variant"] == variant]
        cells = particles * (mine[0]["iterations"] + 1)
        out[variant] = {
            "n": len(mine), "particle_iterations": cells,
            "wall_s": median(r["wall"] for r in mine), "cpu_s": median(r["cpu"] for r in mine),
            "recorder_us": {k: median(r[f"recorder_{k}"] for r in mine) / cells * 1e6 for k in ("cpu", "wall")},
            "bytes_per_pi": {k: v / cells for k, v in mine[-1]["files"].items()},
            "rss_before_mb": median(r["rss_before_mb"] for r in mine),
            "peak_growth_mb": median(r["peak_growth_mb"] for r in mine),
            "late_growth_mb": max(r["late_growth_mb"] for r in mine),
        }
    bare = out["bare"]
    for variant in variants:
        v = out[variant]
        v["recorder_peak_mb"] = v["peak_growth_mb"] - bare["peak_growth_mb"]  # the core's own (numba) left out
        v["minus_bare_us"] = {k: (v[f"{k}_s"] - bare[f"{k}_s"]) / v["particle_iterations"] * 1e6
                              for k in ("cpu", "wall")}
    return out


def report(particles: int, iterations: int, results: dict[str, dict], warm: dict) -> None:
    print(f"{particles} particles x {iterations} iterations (K=8, three_obstacles), "
          f"medians of {results['bare']['n']} rounds")
    for what, seconds in warm.items():
        print(f"  one-off, excluded: {what}: {seconds:.3f} s wall")
    print(f"  {'variant':9s} {'plan s':>7s} {'CPU s':>7s} | {'us/pi CPU':>9s} {'wall':>6s} |"
          f" {'-bare CPU':>9s} {'wall':>6s} | {'rrd B/pi':>8s} {'mcap B/pi':>9s} | {'RSS MB':>6s}"
          f" {'+peak':>6s} {'-bare':>6s} {'+late':>6s}")
    for variant, r in results.items():
        us, minus, size = r["recorder_us"], r["minus_bare_us"], r["bytes_per_pi"]
        print(f"  {variant:9s} {r['wall_s']:7.3f} {r['cpu_s']:7.3f} | {us['cpu']:9.2f} {us['wall']:6.2f} |"
              f" {minus['cpu']:9.2f} {minus['wall']:6.2f} | {size.get('rrd', 0):8.0f} {size.get('mcap', 0):9.0f} |"
              f" {r['rss_before_mb']:6.0f} {r['peak_growth_mb']:6.0f} {r['recorder_peak_mb']:6.0f}"
              f" {r['late_growth_mb']:6.0f}")
    if (particles, iterations) == TARGET_SIZE and "both" in results:
        both = results["both"]["recorder_us"]
        met = max(both.values()) <= TARGET_US
        print(f"  target: both <= {TARGET_US} us per particle-iteration: {both['cpu']:.2f} CPU, "
              f"{both['wall']:.2f} wall -> {'met' if met else 'NOT met'}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="100 x 300 only")
    parser.add_argument("--sizes", help="comma-separated PARTICLESxITERATIONS (default: the three sizes)")
    parser.add_argument("--compressions", action="store_true",
                        help="also the .mcap alone with zstd and with no chunk compression (lz4 is the default)")
    parser.add_argument("--only", help="comma-separated variants to run beside bare, e.g. mcap,mcap/none")
    parser.add_argument("--repeats", type=int, default=3, help="rounds (processes per variant) per size")
    parser.add_argument("--end-to-end", type=int, metavar="N", default=0,
                        help="instead: N interleaved rounds of the whole `psoviz run` with and without each recorder")
    parser.add_argument("--json", type=Path, help="also write the figures to this file")
    parser.add_argument("--child", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        print(json.dumps(child(*json.loads(args.child))))
        return
    if args.end_to_end:
        end_to_end(args.end_to_end)
        return
    sizes = [tuple(int(x) for x in size.split("x")) for size in args.sizes.split(",")] if args.sizes \
        else SIZES[:1] if args.quick else SIZES
    print(f"load average before: {os.getloadavg()[0]:.1f} (2-core machine shared with other engineers)")
    variants = VARIANTS + (("mcap/zstd", "mcap/none") if args.compressions else ())
    if args.only:
        variants = ("bare", *args.only.split(","))
    figures = {}
    for particles, iterations in sizes:
        runs, warm = measure(particles, iterations, args.repeats, variants)
        results = summarize(runs, particles, variants)
        report(particles, iterations, results, warm)
        figures[f"{particles}x{iterations}"] = results
    print(f"load average after: {os.getloadavg()[0]:.1f}")
    if args.json:
        args.json.write_text(json.dumps(figures, indent=2))


if __name__ == "__main__":
    main()
