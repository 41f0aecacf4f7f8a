"""The Rerun recording's schema as data: timeline, entity paths, run status fields.

Documented for users in docs/recording-format.md; change both together.
"""

from __future__ import annotations

TIMELINE = "iteration"

# Top-level roots; each view of the default blueprint (and of `psoviz render`) is rooted at one.
WORLD_2D = "world"  # the map seen from above, y up (a static flip transform on this root)
WORLD_3D = "world3d"  # obstacles as blocks, the swarm lifted by cost
METRICS = "metrics"  # time series, one Scalars entity per metric
EVENTS = "events"  # TextLog of gbest improvements, rho changes, the stop reason
RUN = "run"  # the scenario document and the run's status (complete / interrupted)
# 2D map, static (the WORLD_2D root carries the y-up flip and the particle AnnotationContext).
MAP_IMAGE = f"{WORLD_2D}/map"  # occupancy image: free space, obstacles, inflated footprint
MAP_GRID = f"{WORLD_2D}/grid"
MAP_BORDER = f"{WORLD_2D}/border"
MAP_OBSTACLES = f"{WORLD_2D}/obstacles"  # Boxes2D outlines, labelled
MAP_INFLATED = f"{WORLD_2D}/obstacles_inflated"  # only when clearance > 0
MAP_START = f"{WORLD_2D}/start"
MAP_GOAL = f"{WORLD_2D}/goal"
MAP_OPTIMUM = f"{WORLD_2D}/optimum"  # the exact shortest path
# 2D swarm, one row per recorded iteration; instance i is particle i (class_id i) in every row.
SWARM_PATHS = f"{WORLD_2D}/swarm/paths"  # LineStrips2D + per-particle cost terms (PARTICLE_VALUES)
SWARM_WAYPOINTS = f"{WORLD_2D}/swarm/waypoints"  # Points2D, K per particle
SWARM_VELOCITIES = f"{WORLD_2D}/swarm/velocities"  # Arrows2D at the waypoints
SWARM_PBEST = f"{WORLD_2D}/swarm/pbest"  # LineStrips2D of personal bests
GBEST_PATH = f"{WORLD_2D}/gbest"  # LineStrips2D, one strip + the leading particle's index
# 3D scene (z up): blocks on the floor, the swarm lifted by cost.
SCENE_FLOOR = f"{WORLD_3D}/floor"
SCENE_OBSTACLES = f"{WORLD_3D}/obstacles"  # solid Boxes3D
SCENE_INFLATED = f"{WORLD_3D}/obstacles_inflated"
SCENE_START = f"{WORLD_3D}/start"
SCENE_GOAL = f"{WORLD_3D}/goal"
SCENE_OPTIMUM = f"{WORLD_3D}/optimum"
SCENE_GBEST = f"{WORLD_3D}/gbest"
SCENE_SWARM = f"{WORLD_3D}/swarm"  # LineStrips3D, height = cost_height(cost)
# Run metadata, static.
RUN_SCENARIO = f"{RUN}/scenario"  # TextDocument: the resolved scenario as YAML
RUN_STATUS = f"{RUN}/status"  # TextDocument + AnyValues (RUN_STATUS_FIELDS); rewritten at close
RUN_STATUS_FIELDS = (
    "status", "scenario", "seed", "particles", "waypoints", "record_every", "stop_reason",
    "iterations", "iterations_recorded", "gbest_cost", "gbest_length", "optimal_length",
    "collision_free", "psoviz_version", "optimizer", "optimizer_settings",  # the settings as sorted JSON
)
# A recording property (rec.send_property: entity /__properties/optimizer): name and settings (JSON).
OPTIMIZER_PROPERTY = "optimizer"
STATUS_INCOMPLETE = "incomplete"  # written at open; left so when the process dies
STATUS_COMPLETE = "complete"
STATUS_INTERRUPTED = "interrupted"  # Ctrl-C: the file holds the iterations run so far
# Time series: one Scalars entity per metric, f"{METRICS}/{name}".
METRIC_NAMES = (
    "gbest_cost", "gbest_length", "mean_cost", "median_cost", "diversity", "mean_speed",
    "feasible_fraction", "rho", "inertia",
)
OPTIMAL_LENGTH_SERIES = f"{METRICS}/optimal_length"  # the exact optimum, a flat reference line
# SwarmState.extras (a user loop's own numbers, psoviz.Recording): one Scalars entity each.
EXTRAS = f"{METRICS}/extras"
# AnyValues components on SWARM_PATHS, one value per particle.
PARTICLE_VALUES = ("cost", "length", "collision", "bounds", "pbest_cost", "collision_free")


def metric_path(name: str) -> str:
    """The entity of one time series."""
    return f"{METRICS}/{name}"


def extra_path(name: str) -> str:
    """The entity of one of the extras' time series (``name``: letters, digits, underscores)."""
    return f"{EXTRAS}/{name}"

# A comparison recording (psoviz compare, psoviz diff --view): the shared scene at the roots
# above (from the first contender's run), and each contender's whole run below its own root,
# f"{CONTENDERS}/{name}/" + any path above (e.g. contenders/paper/world/gbest).
CONTENDERS = "contenders"
COMPARISON = "comparison"
COMPARISON_EVENTS = f"{COMPARISON}/events"  # TextLog: the fork, per contender how its run ended
COMPARISON_FORK = f"{COMPARISON}/fork"  # Scalars at the fork's iteration: a vertical line in the cost plot
COMPARISON_SUMMARY = f"{COMPARISON}/summary"  # TextDocument: the contenders and their results


def contender_root(name: str) -> str:
    """The entity root of one contender of a comparison."""
    return f"{CONTENDERS}/{name}"
