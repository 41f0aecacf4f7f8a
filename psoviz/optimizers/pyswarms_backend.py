"""pyswarms' GlobalBestPSO and LocalBestPSO, built from its public backend, one iteration per step.

``pyswarms-global`` is GlobalBestPSO (the ``Star`` topology: every particle follows the best of
all), ``pyswarms-local`` LocalBestPSO (the ``Ring`` topology: each follows the best of its ``k``
nearest particles in the ``p``-norm, recomputed every iteration). Each step does what one
iteration of their ``optimize`` loop does, with pyswarms' own functions: the topology's
``compute_gbest``, ``compute_velocity`` and ``compute_position`` (with GlobalBestPSO's default
handlers: positions wrap around the box ("periodic"), velocities unclamped), then psoviz's
path cost and ``pyswarms.backend.operators.compute_pbest``. The initial swarm is pyswarms'
``create_swarm``: positions uniform in the box, velocities uniform in [0, 1).

Determinism: pyswarms draws from numpy's global generator (``np.random.uniform``). Each
``initialize`` and ``step`` seeds that generator from the run's ``rng`` and restores the
caller's state afterwards (``np.random.get_state``/``set_state``), so a run is a function of
its seed and the caller's global stream is left as it was. Not thread-safe: another thread
drawing from ``np.random`` during a step would see and change the optimizer's numbers.

Logging: pyswarms configures the root logger whenever it makes an object (a handler on
stderr, a ``report.log`` in the working directory). psoviz makes its objects with pyswarms'
``LOG_CFG`` pointed at a configuration that changes nothing (``pyswarms_logging.yaml``), once
per optimizer, and restores ``LOG_CFG`` afterwards: the caller's logging stays as it was.

Needs pyswarms (``pip install 'psoviz[pyswarms]'``); it is imported when an optimizer is made.
"""

from __future__ import annotations

import contextlib
import importlib.util
import os
from pathlib import Path
from typing import Any, Iterator, NamedTuple

import numpy as np

from ..errors import InputError, RecordingError
from ..pso import SwarmState
from .base import Problem, iteration_limit
from .states import first_state, next_state

__all__ = ["PyswarmsPSO", "require_pyswarms", "seeded_global_random"]

# pyswarms' usual constriction setting (Clerc and Kennedy), as in benchmarks/peer_pyswarms.py.
DEFAULT_OPTIONS = {"c1": 1.49445, "c2": 1.49445, "w": 0.729}
DEFAULT_NEIGHBOURS = {"k": 5, "p": 2}  # LocalBestPSO: 5 nearest (the particle itself included), Euclidean
BOUNDARY = "periodic"  # GlobalBestPSO's and LocalBestPSO's default boundary handler
VELOCITY = "unmodified"  # and velocity handler (no clamp)
QUIET_LOGGING_CONFIG = Path(__file__).with_name("pyswarms_logging.yaml")  # pyswarms LOG_CFG that changes nothing


def require_pyswarms(name: str) -> None:
    """Raise :class:`~psoviz.errors.InputError` in one line when pyswarms is not installed."""
    if importlib.util.find_spec("pyswarms") is None:
        raise InputError(f"optimizer {name} needs pyswarms: pip install 'psoviz[pyswarms]'")


@contextlib.contextmanager
def seeded_global_random(rng: np.random.Generator) -> Iterator[None]:
    """numpy's global generator seeded from ``rng`` inside, the caller's state restored after."""
    saved = np.random.get_state()
    np.random.seed(int(rng.integers(0, 2**32)))
    try:
        yield
    finally:
        np.random.set_state(saved)


@contextlib.contextmanager
def _logging_left_alone() -> Iterator[None]:
    """pyswarms' objects made with its LOG_CFG naming a configuration that changes nothing."""
    saved = os.environ.get("LOG_CFG")
    os.environ["LOG_CFG"] = str(QUIET_LOGGING_CONFIG)
    try:
        yield
    finally:
        if saved is None:
            os.environ.pop("LOG_CFG", None)
        else:
            os.environ["LOG_CFG"] = saved


class _Backend(NamedTuple):
    """The pyswarms functions and objects one optimizer uses (its handlers and topology hold no run state)."""

    topology: Any
    velocity_handler: Any
    boundary_handler: Any
    compute_pbest: Any
    create_swarm: Any
    swarm: Any  # the Swarm class


def _backend(topology: str) -> _Backend:
    with _logging_left_alone():
        from pyswarms.backend.generators import create_swarm
        from pyswarms.backend.handlers import BoundaryHandler, VelocityHandler
        from pyswarms.backend.operators import compute_pbest
        from pyswarms.backend.swarms import Swarm
        from pyswarms.backend.topology import Ring, Star

        # Ring(static=False): the neighbours are found again at every iteration, as LocalBestPSO's default.
        return _Backend(Star() if topology == "global" else Ring(static=False), VelocityHandler(strategy=VELOCITY),
                        BoundaryHandler(strategy=BOUNDARY), compute_pbest, create_swarm, Swarm)


class PyswarmsPSO:
    """GlobalBestPSO (``topology="global"``) or LocalBestPSO (``"local"``) through pyswarms' backend.

    ``options``: pyswarms' ``c1``, ``c2``, ``w`` (and ``k``, ``p`` for the local one), as its
    optimizers take them; missing keys take :data:`DEFAULT_OPTIONS` (and ``DEFAULT_NEIGHBOURS``).
    """

    def __init__(self, topology: str = "global", options: dict[str, float] | None = None):
        if topology not in ("global", "local"):
            raise InputError(f"PyswarmsPSO topology: expected 'global' or 'local', got {topology!r}")
        self.topology = topology
        self.name = f"pyswarms-{topology}"
        require_pyswarms(self.name)
        defaults = {**DEFAULT_OPTIONS, **(DEFAULT_NEIGHBOURS if topology == "local" else {})}
        unknown = sorted(set(options or {}) - set(defaults))
        if unknown:
            raise InputError(f"{self.name} options: unknown {unknown[0]!r}, expected some of {sorted(defaults)}")
        self.options = {**defaults, **(options or {})}
        self._parts: _Backend | None = None

    @property
    def _pyswarms(self) -> _Backend:
        if self._parts is None:
            self._parts = _backend(self.topology)
        return self._parts

    def settings(self) -> dict[str, Any]:
        topology = "Star" if self.topology == "global" else "Ring"
        return {**self.options, "topology": topology, "bh_strategy": BOUNDARY, "vh_strategy": VELOCITY,
                "velocity_clamp": None, "pyswarms_version": _pyswarms_version()}

    def initialize(self, problem: Problem, rng: np.random.Generator) -> SwarmState:
        n, k, _ = problem.shape
        self._check(problem)
        create_swarm = self._pyswarms.create_swarm
        with seeded_global_random(rng):
            swarm = create_swarm(n_particles=n, dimensions=2 * k, bounds=_box(problem), options=dict(self.options))
        positions = swarm.position.reshape(problem.shape)
        if problem.seed_positions is not None:  # init: expert
            positions[: len(problem.seed_positions)] = problem.seed_positions
        return first_state(problem, positions, swarm.velocity, inertia=self.options["w"])

    def step(self, problem: Problem, state: SwarmState, rng: np.random.Generator) -> SwarmState:
        parts = self._pyswarms
        swarm = self._swarm(state)
        topology = parts.topology
        bounds = _box(problem)
        with seeded_global_random(rng):
            # As in their optimize loop: the bests of the evaluated swarm, then velocity and position.
            swarm.best_pos, swarm.best_cost = self._best(topology, swarm)
            swarm.velocity = topology.compute_velocity(swarm, None, parts.velocity_handler, bounds)
            swarm.position = topology.compute_position(swarm, bounds, parts.boundary_handler)
        positions = swarm.position.reshape(problem.shape)
        terms = problem.cost(positions)
        swarm.current_cost = terms.total
        swarm.pbest_pos, swarm.pbest_cost = parts.compute_pbest(swarm)  # eq. (1), which next_state applies too
        state = next_state(problem, state, positions, swarm.velocity, inertia=self.options["w"], terms=terms)
        if not np.array_equal(state.pbest_costs, swarm.pbest_cost):  # a change in pyswarms' compute_pbest
            raise RecordingError(f"{self.name}: pyswarms {_pyswarms_version()}'s personal bests and psoviz's "
                                 f"disagree at iteration {state.iteration}: a pyswarms psoviz was not made for")
        return state

    def stop_reason(self, problem: Problem, state: SwarmState) -> str | None:
        return iteration_limit(problem, state)  # ftol is -inf in both pyswarms optimizers: no early stop

    def _check(self, problem: Problem) -> None:
        if self.topology == "local" and not 1 <= int(self.options["k"]) <= problem.settings.particles:
            raise InputError(f"{self.name}: k = {self.options['k']} neighbours needs at least that many particles, "
                             f"got pso.particles = {problem.settings.particles}")

    def _best(self, topology: Any, swarm: Any) -> tuple[np.ndarray, float]:
        if self.topology == "global":
            return topology.compute_gbest(swarm)
        return topology.compute_gbest(swarm, p=int(self.options["p"]), k=int(self.options["k"]))

    def _swarm(self, state: SwarmState) -> Any:
        """pyswarms' Swarm as it stands after evaluating ``state`` (writable copies of its arrays)."""
        n = state.particles
        return self._pyswarms.swarm(
            position=state.positions.reshape(n, -1).copy(), velocity=state.velocities.reshape(n, -1).copy(),
            options=dict(self.options), pbest_pos=state.pbest_positions.reshape(n, -1).copy(),
            pbest_cost=state.pbest_costs.copy(), current_cost=state.costs.copy(),
        )


def _box(problem: Problem) -> tuple[np.ndarray, np.ndarray]:
    """The free box as pyswarms' bounds over the flattened waypoints [x0, y0, x1, y1, ...]."""
    k = problem.settings.waypoints
    return np.tile(problem.bounds[:2], k), np.tile(problem.bounds[2:], k)


def _pyswarms_version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("pyswarms")
    except PackageNotFoundError:  # importable but not installed as a distribution
        return "unknown"
