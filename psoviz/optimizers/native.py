"""psoviz's own PSO behind the optimizer interface: ``psoviz`` (the default) and ``paper``.

* ``psoviz``: :mod:`psoviz.pso` with the scenario's settings: sub-swarms that merge into one
  gbest swarm, GCPSO (eq. 5), the stop on convergence. Its recordings are the ones psoviz
  always wrote, bit for bit.
* ``paper``: the paper's algorithm (Atiku et al., WCE 2018, section II.E): one gbest swarm from
  the first iteration (eqs. 1-4), its global-best particle perturbed by eq. (5), which psoviz
  implements as van den Bergh's GCPSO (rho doubled after s_c successes, halved after f_c
  failures); terminated on convergence (epsilon, patience) or at the iteration limit. It is
  psoviz's step with ``subswarms: 1``, ``gcpso: true``, no restarts and no local refinement
  (``restart_every: 0``, ``refine_every: 0``); every other setting (inertia, c1,
  c2, rho, s_c, f_c, v_max, the initialization) is the scenario's: the paper gives no values.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .. import pso
from ..scenario import PSOSettings
from .base import Problem

__all__ = ["PaperPSO", "PsovizPSO"]


class PsovizPSO:
    """psoviz's planner: :func:`psoviz.pso.initialize` and :func:`psoviz.pso.step` on the scenario's settings."""

    name = "psoviz"

    OVERRIDES: tuple[tuple[str, Any], ...] = ()  # PSO settings this optimizer replaces in the scenario's

    def settings(self) -> dict[str, Any]:
        """Nothing beyond the scenario's ``pso`` section, which is recorded with every run."""
        return dict(self.OVERRIDES)

    def _settings(self, problem: Problem) -> PSOSettings:
        return problem.settings_with(self.OVERRIDES)

    def initialize(self, problem: Problem, rng: np.random.Generator) -> pso.SwarmState:
        return pso.initialize(self._settings(problem), problem.cost, problem.bounds, problem.start, problem.goal, rng,
                              problem.seed_positions)

    def step(self, problem: Problem, state: pso.SwarmState, rng: np.random.Generator) -> pso.SwarmState:
        settings = self._settings(problem)
        limits = problem.limits(settings, state.positions.shape)
        return pso.step(state, settings, problem.cost, problem.bounds, rng, limits)

    def stop_reason(self, problem: Problem, state: pso.SwarmState) -> str | None:
        return pso.stop_reason(state, self._settings(problem))


class PaperPSO(PsovizPSO):
    """The paper's single gbest swarm with eq. (5) (GCPSO), no sub-swarms."""

    name = "paper"
    # Recorded as its settings: the scenario's, these replaced. psoviz's additions are off: island
    # restarts and the leaders' local refinement are not the paper's.
    OVERRIDES = (("subswarms", 1), ("gcpso", True), ("restart_every", 0), ("refine_every", 0))
