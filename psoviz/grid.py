"""The paper's cell grid: which unit cells an (inflated) obstacle or the border blocks.

Shared by the cells-mode cost (:mod:`psoviz.cost.cells`) and its referee
(:func:`psoviz.reference.grid_optimum`), so the two read one map.
"""

from __future__ import annotations

import numpy as np

from .scenario import Scenario

__all__ = ["blocked_cells"]


def blocked_cells(scenario: Scenario) -> np.ndarray:
    """(H, W) bool: cells whose open interior meets an (inflated) obstacle, or off the free box."""
    w, h = int(scenario.width), int(scenario.height)
    xs, ys = np.arange(w), np.arange(h)
    cells = np.stack(np.meshgrid(xs, ys, indexing="xy"), axis=-1).reshape(-1, 2).astype(float)
    lo, hi = cells, cells + 1.0
    rects = scenario.obstacle_bounds(inflated=True)
    overlap = (
        (np.minimum(hi[:, None, 0], rects[None, :, 2]) > np.maximum(lo[:, None, 0], rects[None, :, 0]))
        & (np.minimum(hi[:, None, 1], rects[None, :, 3]) > np.maximum(lo[:, None, 1], rects[None, :, 1]))
    ).any(axis=1) if len(rects) else np.zeros(len(cells), bool)
    box = scenario.free_box()
    centre = cells + 0.5
    off_box = np.any((centre < box[:2]) | (centre > box[2:]), axis=1)
    return (overlap | off_box).reshape(h, w)
