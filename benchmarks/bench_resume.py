"""What resuming costs: ``psoviz resume`` against the run it continues, and the state channel's share.

    python benchmarks/bench_resume.py              # 100 x 300, resumed at 150, 5 rounds (about half a minute)
    python benchmarks/bench_resume.py --repeats 9

Prints figures; asserts nothing. In one process (imports paid by a warm-up round):

* ``run``: ``psoviz.plan`` of scenarios/three_obstacles.yaml recorded to one .mcap, as
  ``psoviz run --no-rrd`` records it;
* ``resume``: :func:`psoviz.resumption.resume_run` of that file at ``--at`` to a new .mcap
  (reading and restoring iterations 0..N, then the continuation), and the same with
  ``--record-every 5`` parents (iterations between recorded ones are stepped);
* ``state message``: :meth:`Encoders.state` per recorded iteration at 100, 1,000 and 10,000
  particles, beside the swarm message, and the generator-state capture per iteration.

Each round runs the variants in rotated order; medians of CPU seconds (``time.process_time``)
and wall seconds. The machine is shared: read CPU time.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
import timeit
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

import psoviz  # noqa: E402
from psoviz.formats.mcap.encode import Encoders  # noqa: E402
from psoviz.formats.mcap.recorder import McapRecorder  # noqa: E402
from psoviz.resumption import resume_run  # noqa: E402


def _timed(function) -> tuple[float, float]:
    cpu, wall = time.process_time(), time.perf_counter()
    function()
    return time.process_time() - cpu, time.perf_counter() - wall


def _message_costs() -> None:
    enc = Encoders.load()
    rng = np.random.default_rng(0)
    capture = min(timeit.repeat(lambda: rng.bit_generator.state, number=2000, repeat=5)) / 2000
    print(f"generator state capture: {capture * 1e6:.1f} us an iteration")
    base = psoviz.load_scenario(ROOT / "scenarios" / "three_obstacles.yaml")
    for n in (100, 1000, 10000):
        states: list = []
        psoviz.plan(base.with_pso(particles=n, iterations=2), observers=[states.append])
        state, generator = states[-1], rng.bit_generator.state
        cost = min(timeit.repeat(lambda s=state, g=generator: enc.state(s, g), number=100, repeat=5)) / 100
        swarm = min(timeit.repeat(lambda s=state: b"".join(enc.swarm_parts(s)), number=100, repeat=5)) / 100
        print(f"{n:>6} particles: state message {cost * 1e6:7.1f} us ({len(enc.state(state, generator)):,} bytes), "
              f"swarm message {swarm * 1e6:7.1f} us")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--at", type=int, default=150)
    args = parser.parse_args()
    scenario = psoviz.load_scenario(ROOT / "scenarios" / "three_obstacles.yaml")
    optimum = psoviz.optimum_for(scenario)
    folder = Path(tempfile.mkdtemp(prefix="bench-resume-"))
    parents = {every: folder / f"every{every}" / "three_obstacles.mcap" for every in (1, 5)}
    for every, path in parents.items():
        path.parent.mkdir()
        psoviz.plan(scenario, observers=[McapRecorder(path, record_every=every)], optimum=optimum)
    variants = {
        "run": lambda: psoviz.plan(scenario, observers=[McapRecorder(folder / "run.mcap")], optimum=optimum),
        "resume": lambda: resume_run(parents[1], args.at, out_dir=folder, rrd=False),
        "resume/every5": lambda: resume_run(parents[5], args.at + 2, out_dir=folder, rrd=False),
    }
    for function in variants.values():  # warm-up: imports, caches
        function()
    figures: dict[str, list[tuple[float, float]]] = {name: [] for name in variants}
    names = list(variants)
    for round_ in range(args.repeats):
        for name in names[round_ % len(names):] + names[: round_ % len(names)]:
            figures[name].append(_timed(variants[name]))
    print(f"three_obstacles, {scenario.pso.particles} particles x {scenario.pso.iterations} iterations, "
          f"resumed at {args.at} (every5: at {args.at + 2}); medians of {args.repeats}")
    for name, values in figures.items():
        cpu = statistics.median(v[0] for v in values)
        wall = statistics.median(v[1] for v in values)
        print(f"  {name:14} CPU {cpu:6.3f} s   wall {wall:6.3f} s")
    _message_costs()


if __name__ == "__main__":
    main()
