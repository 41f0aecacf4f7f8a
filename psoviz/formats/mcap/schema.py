"""The MCAP recording's schema as data: topics, message schemas, timestamps.

Documented for users in docs/recording-format.md; change both together.
"""

from __future__ import annotations

# Plain data only: psoviz/formats/mcap/encode.py builds the Protobuf descriptors from it at run
# time (no protoc, no generated code) and embeds them in every file.
MCAP_PROFILE = "psoviz"  # Header.profile; readers refuse an MCAP without it
MCAP_LIBRARY = "psoviz"  # Header.library: pinned, no package versions, so bytes are reproducible
MCAP_FORMAT_VERSION = 1  # bump when a topic or a field changes meaning
MCAP_NS_PER_ITERATION = 1_000_000_000  # log/publish time of iteration i is i seconds after t=0
MCAP_RUN_METADATA = "psoviz.run"  # Metadata record written at close: complete, stop_reason, ...
MCAP_RESUME_METADATA = "psoviz.resume"  # Metadata record of a resumed run: parent, iteration, changes

TOPIC_RUN = "/psoviz/run"  # psoviz.Run, once at t=0: scenario, seed, versions, optimum
TOPIC_SWARM = "/psoviz/swarm"  # psoviz.Swarm, every recorded iteration: the whole swarm, exact
# psoviz.State, every recorded iteration: with /psoviz/swarm and /psoviz/gbest, all a run needs to go on
TOPIC_STATE = "/psoviz/state"
TOPIC_GBEST = "/psoviz/gbest"  # psoviz.GlobalBest, every iteration
TOPIC_METRICS = "/psoviz/metrics"  # psoviz.Metrics, every iteration
TOPIC_SUMMARY = "/psoviz/summary"  # psoviz.Summary, once at close (also when interrupted)
TOPIC_EVENTS = "/psoviz/events"  # foxglove.Log, one message per event
TOPIC_POINTS = "/psoviz/swarm/points"  # foxglove.PointCloud, every recorded iteration: waypoints
TOPIC_SCENE_WORLD = "/psoviz/scene/world"  # foxglove.SceneUpdate, once: border, obstacles, start, goal, optimum
TOPIC_SCENE_GBEST = "/psoviz/scene/gbest"  # foxglove.SceneUpdate, whenever the global best changes
# The same scene drawn in dots, for viewers that do not draw SceneUpdate (Rerun):
TOPIC_SCENE_WORLD_POINTS = "/psoviz/scene/world/points"  # foxglove.PointCloud, once
TOPIC_SCENE_GBEST_POINTS = "/psoviz/scene/gbest/points"  # foxglove.PointCloud, whenever the global best changes
# The swarm for Foxglove's 3D panel, every recorded iteration (see docs/recording-format.md):
TOPIC_SCENE_PATHS = "/psoviz/scene/paths"  # foxglove.SceneUpdate: every particle's path (free, colliding)
TOPIC_SCENE_PBESTS = "/psoviz/scene/pbests"  # foxglove.SceneUpdate: every personal best's path
TOPIC_SCENE_VELOCITIES = "/psoviz/scene/velocities"  # foxglove.SceneUpdate: waypoint -> waypoint + velocity
SCENE_FRAME = "world"  # frame_id of the Foxglove messages
# The three swarm SceneUpdates draw at most this many particles: every s-th one, s = ceil(n / 100),
# particles 0, s, 2s, ... (all of them up to 100). A drawing, not the data: /psoviz/swarm and
# /psoviz/swarm/points keep every particle. Measured: docs/recording-format.md.
SCENE_MAX_PARTICLES = 100

PROTO_PACKAGE = "psoviz"
PROTO_FILE = "psoviz/recording.proto"
# message -> fields (name, number, type). "repeated double" is packed (proto3): arrays are
# flattened row-major, e.g. Swarm.positions is (particles, waypoints, 2) as [p][k][x, y].
PROTO_MESSAGES: dict[str, tuple[tuple[str, int, str], ...]] = {
    "NamedValues": (("name", 1, "string"), ("values", 2, "repeated double")),
    "NamedValue": (("name", 1, "string"), ("value", 2, "double")),
    "Run": (
        ("format_version", 1, "uint32"),
        ("scenario_name", 2, "string"),
        ("scenario_json", 3, "string"),  # Scenario.to_dict(), resolved, as sorted JSON
        ("seed", 4, "uint64"),
        ("psoviz_version", 5, "string"),
        ("numpy_version", 6, "string"),
        ("python_version", 7, "string"),
        ("mode", 8, "string"),
        ("particles", 9, "uint32"),
        ("waypoints", 10, "uint32"),
        ("iteration_limit", 11, "uint32"),
        ("record_every", 12, "uint32"),
        ("width", 13, "double"),
        ("height", 14, "double"),
        ("start", 15, "repeated double"),  # [x, y]
        ("goal", 16, "repeated double"),  # [x, y]
        ("clearance", 17, "double"),
        ("obstacles", 18, "repeated double"),  # (M, 4) xmin, ymin, xmax, ymax, not inflated
        ("optimum_path", 19, "repeated double"),  # (P, 2)
        ("optimum_length", 20, "double"),  # inf when the goal is unreachable
        ("optimum_method", 21, "string"),
        ("cost_terms", 22, "repeated string"),  # names of Swarm.terms, in order
        ("optimizer", 23, "string"),  # psoviz.optimizers name, e.g. "psoviz", "paper", "pyswarms-global"
        ("optimizer_settings_json", 24, "string"),  # its settings() as sorted JSON
    ),
    "Swarm": (
        ("iteration", 1, "uint32"),
        ("particles", 2, "uint32"),  # n
        ("waypoints", 3, "uint32"),  # K
        ("positions", 4, "repeated double"),  # (n, K, 2)
        ("velocities", 5, "repeated double"),  # (n, K, 2)
        ("costs", 6, "repeated double"),  # (n,) total cost = sum of the terms
        ("terms", 7, "repeated NamedValues"),  # each (n,): length, collision, bounds
        ("pbest_positions", 8, "repeated double"),  # (n, K, 2)
        ("pbest_costs", 9, "repeated double"),  # (n,)
        ("pbest_lengths", 10, "repeated double"),  # (n,)
    ),
    # The rest of the optimizer's state (psoviz.pso.SwarmState) beside Swarm and GlobalBest of the same
    # iteration, and the random generator's state after it: what `psoviz resume` continues from.
    "State": (
        ("iteration", 1, "uint32"),
        ("generator", 2, "string"),  # numpy's bit_generator.state after this iteration, as sorted JSON
        ("collision_free", 3, "repeated bool"),  # (n,) the cost's verdict on the current positions
        ("pbest_collision_free", 4, "repeated bool"),  # (n,) its verdict on each personal best
        ("subswarm", 5, "repeated uint32"),  # (n,) the island of each particle, all 0 once merged
        ("events", 6, "repeated StateEvent"),  # this iteration's events, with their kinds
        ("stop_reason", 7, "string"),  # set on the run's last state ("" otherwise)
    ),
    "StateEvent": (("kind", 1, "string"), ("text", 2, "string")),  # psoviz.events.EventKind name, text
    "GlobalBest": (
        ("iteration", 1, "uint32"),
        ("index", 2, "uint32"),  # tau: the particle whose personal best is the global best
        ("position", 3, "repeated double"),  # (K, 2)
        ("cost", 4, "double"),
        ("length", 5, "double"),
        ("rho", 6, "double"),  # GCPSO search radius for the next step
        ("path", 7, "repeated double"),  # (P, 2) start, waypoints (or cells), goal
        ("collision_free", 8, "bool"),
        ("inertia", 9, "double"),  # omega used to reach this state
        ("successes", 10, "uint32"),
        ("failures", 11, "uint32"),
        ("stall", 12, "uint32"),
        ("refinements", 13, "uint32"),  # leader paths the local refinement has improved so far in the run
    ),
    "Metrics": (
        ("iteration", 1, "uint32"),
        ("gbest_cost", 2, "double"),
        ("gbest_length", 3, "double"),
        ("mean_cost", 4, "double"),
        ("median_cost", 5, "double"),
        ("diversity", 6, "double"),
        ("mean_speed", 7, "double"),
        ("feasible_fraction", 8, "double"),
        ("rho", 9, "double"),
        ("inertia", 10, "double"),
        ("other", 15, "repeated NamedValue"),  # any metric not listed above, by name
    ),
    "Summary": (
        ("iteration", 1, "uint32"),  # the last iteration run
        ("complete", 2, "bool"),  # false when the run was interrupted
        ("stop_reason", 3, "string"),  # "iteration limit", "converged" or "interrupted"
        ("cost", 4, "double"),
        ("path", 5, "repeated double"),  # (P, 2) the global best's path
        ("path_length", 6, "double"),
        ("collision_free", 7, "bool"),
        ("collision_length", 8, "double"),
        ("out_of_bounds_length", 9, "double"),
        ("smoothness", 10, "double"),
        ("clearance", 11, "double"),
        ("optimal_length", 12, "double"),
        ("gap_percent", 13, "double"),  # NaN when not comparable
        ("first_feasible_iteration", 14, "int32"),  # -1: never collision-free
        ("swarm_messages", 15, "uint32"),  # messages written on TOPIC_SWARM
    ),
}
# topic -> message type (psoviz.* built from PROTO_MESSAGES, foxglove.* from foxglove-schemas-protobuf)
MCAP_TOPICS: dict[str, str] = {
    TOPIC_RUN: "psoviz.Run",
    TOPIC_SWARM: "psoviz.Swarm",
    TOPIC_STATE: "psoviz.State",
    TOPIC_GBEST: "psoviz.GlobalBest",
    TOPIC_METRICS: "psoviz.Metrics",
    TOPIC_SUMMARY: "psoviz.Summary",
    TOPIC_EVENTS: "foxglove.Log",
    TOPIC_POINTS: "foxglove.PointCloud",
    TOPIC_SCENE_WORLD: "foxglove.SceneUpdate",
    TOPIC_SCENE_GBEST: "foxglove.SceneUpdate",
    TOPIC_SCENE_WORLD_POINTS: "foxglove.PointCloud",
    TOPIC_SCENE_GBEST_POINTS: "foxglove.PointCloud",
    TOPIC_SCENE_PATHS: "foxglove.SceneUpdate",
    TOPIC_SCENE_PBESTS: "foxglove.SceneUpdate",
    TOPIC_SCENE_VELOCITIES: "foxglove.SceneUpdate",
}
