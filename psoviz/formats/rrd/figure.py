"""A blueprint of one view alone, every panel hidden: what ``psoviz render`` shoots as a figure."""

from __future__ import annotations

from typing import Any

__all__ = ["alone"]


def alone(view: Any) -> Any:
    """``view`` filling the viewer: no blueprint, selection, time or top panel, no views added by Rerun."""
    import rerun.blueprint as rrb

    return rrb.Blueprint(
        view,
        rrb.BlueprintPanel(state="hidden"),
        rrb.SelectionPanel(state="hidden"),
        rrb.TimePanel(state="hidden", play_state="following"),
        rrb.TopPanel(state="hidden"),
        auto_views=False,
    )
