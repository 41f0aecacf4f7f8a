"""The optimizer's whole state in an MCAP recording, and back: what ``psoviz resume`` continues from.

At every recorded iteration (every one with a ``/psoviz/swarm`` message) the file holds the
complete :class:`~psoviz.pso.SwarmState` and the random generator's state after it, across
three messages of that iteration:

* ``/psoviz/swarm``: positions, velocities, costs and their terms, the personal bests;
* ``/psoviz/gbest``: tau, inertia, rho, the GCPSO counters, the stall counter and the refinements so far;
* ``/psoviz/state`` (``psoviz.State``): the rest, and numpy's ``bit_generator.state``.

:data:`RECORDED` says where each field of SwarmState is; a field that is in neither it nor
:data:`DERIVED` fails tests/test_resume_state.py, so a field added to the core cannot go
unrecorded. :func:`restore_state` builds the state back, bit for bit; the message is encoded by
:meth:`psoviz.formats.mcap.encode.Encoders.state`.

Example::

    swarm, gbest, state = (records of one iteration on the three topics, decoded)
    restored, generator = restore_state(swarm, gbest, state)
    rng = np.random.default_rng(); rng.bit_generator.state = generator
"""

from __future__ import annotations

import json
from typing import Any, Mapping

import numpy as np

from ...cost.base import CostTerms
from ...errors import RecordingError
from ...events import Event, EventKind
from ...pso import SwarmState
from . import schema as S

__all__ = ["DERIVED", "RECORDED", "RECORDED_TERMS", "restore_state"]

# SwarmState field -> where a recording holds it (topic and field of the same iteration).
RECORDED: dict[str, str] = {
    "iteration": f"{S.TOPIC_SWARM} iteration",
    "positions": f"{S.TOPIC_SWARM} positions",
    "velocities": f"{S.TOPIC_SWARM} velocities",
    "costs": f"{S.TOPIC_SWARM} costs",
    "terms": f"{S.TOPIC_SWARM} terms and {S.TOPIC_STATE} collision_free (see RECORDED_TERMS)",
    "pbest_positions": f"{S.TOPIC_SWARM} pbest_positions",
    "pbest_costs": f"{S.TOPIC_SWARM} pbest_costs",
    "pbest_lengths": f"{S.TOPIC_SWARM} pbest_lengths",
    "gbest_index": f"{S.TOPIC_GBEST} index",
    "inertia": f"{S.TOPIC_GBEST} inertia",
    "rho": f"{S.TOPIC_GBEST} rho",
    "successes": f"{S.TOPIC_GBEST} successes",
    "failures": f"{S.TOPIC_GBEST} failures",
    "stall": f"{S.TOPIC_GBEST} stall",
    "refinements": f"{S.TOPIC_GBEST} refinements",
    "events": f"{S.TOPIC_STATE} events",
    "subswarm": f"{S.TOPIC_STATE} subswarm",
    "stop_reason": f"{S.TOPIC_STATE} stop_reason",
    "pbest_collision_free": f"{S.TOPIC_STATE} pbest_collision_free",
}
# SwarmState field -> why a resumed run need not restore it from /psoviz/state (computed from the
# recorded fields, or read by no step). A cache or a view added to the state belongs here.
DERIVED: dict[str, str] = {
    "extras": f"a user loop's own metrics (psoviz.Recording), on {S.TOPIC_METRICS} other; never read by a step",
}
# CostTerms field -> where it is: the named terms (CostTerms.names()) on /psoviz/swarm, the verdict on /psoviz/state.
RECORDED_TERMS: dict[str, str] = {
    **{name: f"{S.TOPIC_SWARM} terms[name={name}]" for name in CostTerms.names()},
    "collision_free": f"{S.TOPIC_STATE} collision_free",
}


def restore_state(
    swarm: Mapping[str, Any], gbest: Mapping[str, Any], state: Mapping[str, Any], where: str = "recording",
) -> tuple[SwarmState, dict[str, Any] | None]:
    """The SwarmState recorded at one iteration and the generator's state after it (None if not recorded).

    ``swarm``, ``gbest``, ``state``: that iteration's decoded ``/psoviz/swarm``, ``/psoviz/gbest`` and
    ``/psoviz/state`` messages. Arrays stay read-only views of the message bytes. A message that
    does not fit the others raises :class:`~psoviz.errors.RecordingError` naming ``where``.
    """
    iteration = swarm["iteration"]
    if not (gbest["iteration"] == state["iteration"] == iteration):
        raise RecordingError(f"{where}: the state messages of iteration {iteration} disagree on their iteration")
    n = swarm["particles"]
    try:
        terms = CostTerms(**{name: swarm["terms"][name] for name in CostTerms.names()},
                          collision_free=np.asarray(state["collision_free"], bool))
        events = tuple(Event(EventKind[e["kind"]], e["text"]) for e in state["events"])
    except KeyError as exc:
        raise RecordingError(f"{where}: iteration {iteration}: the recorded state lacks {exc.args[0]!r}") from None
    # An optimizer without islands (a user's loop, pyswarms) records none: restored as None.
    subswarm = np.asarray(state["subswarm"], np.int64) if len(state["subswarm"]) or not n else None
    pbest_free = np.asarray(state["pbest_collision_free"], bool)
    if not (len(subswarm if subswarm is not None else pbest_free) == len(pbest_free) == len(terms.collision_free) == n == len(swarm["costs"])):
        raise RecordingError(f"{where}: iteration {iteration}: the recorded state is not of {n} particles")
    restored = SwarmState(
        iteration=iteration, positions=swarm["positions"], velocities=swarm["velocities"], costs=swarm["costs"],
        terms=terms, pbest_positions=swarm["pbest_positions"], pbest_costs=swarm["pbest_costs"],
        pbest_lengths=swarm["pbest_lengths"], gbest_index=int(gbest["index"]), inertia=float(gbest["inertia"]),
        rho=float(gbest["rho"]), successes=int(gbest["successes"]), failures=int(gbest["failures"]),
        stall=int(gbest["stall"]), events=events, subswarm=subswarm, stop_reason=state["stop_reason"] or None,
        pbest_collision_free=pbest_free, refinements=int(gbest.get("refinements", 0)),
    )
    generator = json.loads(state["generator"]) if state["generator"] else None
    return restored, generator
