"""How much the MCAP recorder costs: time overhead, file size, compression, memory.

    python benchmarks/bench_mcap_recording.py            # everything (about 1.5 minutes)
    python benchmarks/bench_mcap_recording.py --quick    # skip the 1000 x 1000 run

Prints figures and ratios; asserts nothing. Times are CPU seconds of this
process, the best of several interleaved repeats (the machine is shared, and
wall-clock single runs are noisy). The first
recording in a process also pays the one-off import of mcap/protobuf/foxglove
schemas; that is reported on its own line and left out of the ratios.
"""

from __future__ import annotations

import argparse
import gc
import resource
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import psoviz  # noqa: E402
from psoviz.record.mcap_sink import McapRecorder  # noqa: E402

SCENARIO = ROOT / "scenarios" / "three_obstacles.yaml"


def scenario(particles: int, iterations: int, waypoints: int = 8) -> psoviz.Scenario:
    # patience past the limit: every run does all its iterations, so sizes and times compare
    return psoviz.load_scenario(SCENARIO).with_pso(
        particles=particles, iterations=iterations, waypoints=waypoints, patience=iterations + 1
    )


def timed(function) -> float:
    """CPU seconds of this process (user + system, file writes included): on a shared machine
    wall time mostly measures the neighbours."""
    gc.collect()
    began = time.process_time()
    function()
    return time.process_time() - began


def peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def overhead(directory: Path, repeats: int) -> None:
    s = scenario(100, 300)
    optimum = psoviz.optimum_for(s)  # computed once: the same for both, not what is measured
    first = directory / "first.mcap"
    t_first = timed(lambda: psoviz.plan(s, optimum=optimum, observers=[McapRecorder(first)]))
    print("100 particles x 300 iterations (K=8)")
    print(f"  first recording in the process (includes imports): {t_first:.3f} s")
    for compression in ("lz4", "zstd"):
        bare, recorded = [], []
        out = directory / f"run-{compression}.mcap"
        for _ in range(repeats):
            bare.append(timed(lambda: psoviz.plan(s, optimum=optimum)))
            recorded.append(
                timed(lambda: psoviz.plan(s, optimum=optimum, observers=[McapRecorder(out, compression=compression)]))
            )
        b, r = min(bare), min(recorded)
        size = out.stat().st_size
        print(
            f"  {compression:4s}: bare {b:.3f} s, recorded {r:.3f} s, overhead {r / b - 1:+.0%} "
            f"(x{r / b:.2f}), file {size / 1e6:.2f} MB, {size / (100 * 301):.0f} B/particle-iteration"
        )
    states = []
    psoviz.plan(s, optimum=optimum, observers=[states.append])
    t_metrics = timed(lambda: [state.metrics for state in states])
    print(f"  of which SwarmState.metrics (shared by every sink): {t_metrics:.3f} s")


def large(directory: Path) -> None:
    s = scenario(1000, 1000)
    out = directory / "large.mcap"
    optimum = psoviz.optimum_for(s)
    print("1000 particles x 1000 iterations (K=8), lz4")
    before = peak_rss_mb()
    t = timed(lambda: psoviz.plan(s, optimum=optimum, observers=[McapRecorder(out)]))
    after = peak_rss_mb()
    size = out.stat().st_size
    print(
        f"  recorded in {t:.1f} s, file {size / 1e6:.0f} MB, {size / (1000 * 1001):.0f} B/particle-iteration, "
        f"peak RSS {before:.0f} -> {after:.0f} MB"
    )
    t_bare = timed(lambda: psoviz.plan(s, optimum=optimum))
    print(f"  bare run {t_bare:.1f} s: overhead x{t / t_bare:.2f}")
    from psoviz.record.mcap_read import mcap_info

    t_info = timed(lambda: mcap_info(out))
    print(f"  mcap_info on it: {t_info:.2f} s")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="skip the 1000 x 1000 run")
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="psoviz-bench-") as tmp:
        overhead(Path(tmp), args.repeats)
        if not args.quick:
            large(Path(tmp))


if __name__ == "__main__":
    main()
