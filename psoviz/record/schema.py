"""The recording schema as data: Rerun entity paths and MCAP topics.

Documented for users in docs/recording-format.md; change both together.
"""

from __future__ import annotations

# --- Rerun ---------------------------------------------------------------------
TIMELINE = "iteration"

# --- MCAP ----------------------------------------------------------------------
