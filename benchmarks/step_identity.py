"""Whether a change to the PSO core keeps its bits: every state of long runs, saved and compared.

    python benchmarks/step_identity.py save before.npz      # on the old code
    python benchmarks/step_identity.py compare before.npz   # on the new code: np.array_equal per array
    python benchmarks/step_identity.py --cost numpy save numpy.npz       # the path cost in numpy,
    python benchmarks/step_identity.py --cost compiled compare numpy.npz # against its numba kernel

Each run does 3,000 steps (iterations = patience = 3000) of a few scenarios and seeds that
exercise every branch of ``step``: sub-swarms and their merge (with and without sharing the
best), GCPSO on and off, one swarm throughout, continuous and cells mode. Every state's
arrays are hashed on the way, and the last state is kept whole.
"""

from __future__ import annotations

import argparse
import hashlib
import sys
from pathlib import Path

import numpy as np

import psoviz

ROOT = Path(__file__).resolve().parent.parent
STEPS = 3000
RUNS = (  # (scenario file, seed, PSO changes)
    ("three_obstacles", 0, {}),
    ("narrow_gap", 1, {"merge_share": False}),
    ("trap", 2, {"gcpso": False}),
    ("two_obstacles", 3, {"subswarms": 1}),
    ("rectangles", 4, {"mode": "cells"}),
)
FIELDS = ("positions", "velocities", "costs", "pbest_positions", "pbest_costs", "pbest_lengths", "subswarm")


def run(name: str, seed: int, changes: dict) -> dict[str, np.ndarray]:
    scenario = psoviz.load_scenario(ROOT / "scenarios" / f"{name}.yaml").with_pso(
        iterations=STEPS, patience=STEPS, particles=100, **changes)
    digest = hashlib.sha256()
    last = []

    def observe(state) -> None:
        for field in FIELDS:
            digest.update(np.ascontiguousarray(getattr(state, field)).tobytes())
        digest.update(repr((state.gbest_index, state.rho, state.successes, state.failures, state.stall,
                            state.inertia)).encode())
        last[:] = [state]

    psoviz.plan(scenario, seed=seed, observers=[observe])
    state = last[0]
    assert state.iteration == STEPS, state.iteration
    out = {field: np.asarray(getattr(state, field)) for field in FIELDS}
    out["scalars"] = np.array([state.gbest_index, state.rho, state.successes, state.failures, state.stall])
    out["every_state_sha256"] = np.frombuffer(digest.digest(), dtype=np.uint8)
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("action", choices=("save", "compare"))
    parser.add_argument("file", type=Path)
    parser.add_argument("--cost", choices=("auto", "numpy", "compiled"), default="auto",
                        help="the continuous path cost's implementation (auto: by problem size)")
    args = parser.parse_args()
    if args.cost != "auto":
        from psoviz.cost import continuous

        continuous.COMPILED_FROM = 0 if args.cost == "compiled" else 10**30
    results = {f"{name}-{seed}-{key}": value for name, seed, changes in RUNS
               for key, value in run(name, seed, changes).items()}
    if args.action == "save":
        np.savez(args.file, **results)
        print(f"saved {len(RUNS)} runs of {STEPS} steps to {args.file}")
        return 0
    before = np.load(args.file)
    differing = [key for key in results if not np.array_equal(before[key], results[key])]
    for name, seed, changes in RUNS:
        keys = [k for k in results if k.startswith(f"{name}-{seed}-")]
        same = not any(k in differing for k in keys)
        print(f"{name:16} seed {seed} {str(changes):28} {STEPS} steps: "
              f"{'bit-identical' if same else 'DIFFERENT'} ({len(keys)} arrays, np.array_equal)")
    return 1 if differing else 0


if __name__ == "__main__":
    sys.exit(main())
