"""The recording schema as data: Rerun entity paths and MCAP topics.

Documented for users in docs/recording-format.md; change both together.
"""

from __future__ import annotations

# --- Rerun ---------------------------------------------------------------------
TIMELINE = "iteration"

# Top-level roots; each view of the default blueprint (and of `psoviz render`) is rooted at one.
WORLD_2D = "world"  # the map seen from above, y up (a static flip transform on this root)
WORLD_3D = "world3d"  # obstacles as blocks, the swarm lifted by cost
METRICS = "metrics"  # time series, one Scalars entity per metric
EVENTS = "events"  # TextLog of gbest improvements, rho changes, the stop reason
RUN = "run"  # the scenario document and the run's status (complete / interrupted)
# (Rerun recorder: add finer entity paths below this line.)

# --- MCAP ----------------------------------------------------------------------
# (MCAP recorder: add topics and schema names below this line.)
