"""Your own optimizer inside psoviz: recorded, diffed and rendered like psoviz's own.

    python examples/own_optimizer.py [OUT_DIR]       # writes OUT_DIR/three_obstacles.rrd and .mcap

A plain global-best PSO with a constant inertia and walls that stop waypoints, written against
psoviz's step protocol: ``name``, ``settings()``, ``initialize(problem, rng)`` and
``step(problem, state, rng)``. psoviz evaluates the path cost (``first_state`` / ``next_state``),
keeps the personal and global bests, and hands every iteration to the recorders.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

import psoviz
from psoviz.optimizers import Problem, first_state, next_state

ROOT = Path(__file__).resolve().parent.parent


class ConstantInertiaPSO:
    name = "constant-inertia-pso"

    def __init__(self, w: float = 0.7, c1: float = 1.5, c2: float = 1.5):
        self.w, self.c1, self.c2 = w, c1, c2

    def settings(self) -> dict:
        return {"w": self.w, "c1": self.c1, "c2": self.c2}

    def initialize(self, problem: Problem, rng: np.random.Generator) -> psoviz.SwarmState:
        low, high = problem.bounds[:2], problem.bounds[2:]
        positions = rng.uniform(low, high, size=problem.shape)
        velocities = rng.uniform(-1.0, 1.0, size=problem.shape) * 0.05 * (high - low)
        return first_state(problem, positions, velocities, inertia=self.w)

    def step(self, problem: Problem, state: psoviz.SwarmState, rng: np.random.Generator) -> psoviz.SwarmState:
        x, v = state.positions, state.velocities
        r1, r2 = rng.random(x.shape), rng.random(x.shape)
        v = self.w * v + self.c1 * r1 * (state.pbest_positions - x) + self.c2 * r2 * (state.gbest_position - x)
        moved = x + v
        x = np.clip(moved, problem.bounds[:2], problem.bounds[2:])
        v = np.where(x != moved, 0.0, v)  # a waypoint stopped by a wall loses that velocity
        return next_state(problem, state, x, v, inertia=self.w)


def main(out_dir: Path) -> psoviz.Result:
    scenario = psoviz.load_scenario(ROOT / "scenarios" / "three_obstacles.yaml").with_pso(particles=40, iterations=80)
    outcome = psoviz.run_scenario(scenario, optimizer=ConstantInertiaPSO(),
                                  recording=psoviz.RecordingOptions(out_dir=out_dir))
    result = outcome.result
    print(f"{result.optimizer['name']}: path {result.path_length:.4f}, optimum {result.optimal_length:.4f}, "
          f"gap {result.gap_percent:.3f} %, collision-free {result.collision_free}")
    for path in outcome.recordings:
        print(f"recording {path}")
    return result


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path("recordings"))
