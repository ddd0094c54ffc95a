"""The estimator node's parameters, as ROS-free data: names, defaults, ranges, validation.

`sngnn_ros.ros.node` turns `PARAMETERS` into declared ROS parameters (each with a
ParameterDescriptor built from its `ParamSpec`), validates every change with
`validate`, and reads the values into the frozen `EstimatorConfig` handed to
the rest of the code. `config/estimator.yaml` lists the same defaults (a test
checks that).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, fields
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..core.costmap import COST_SHAPES
from ..core.interactions import FACING_DEG, HH_DISTANCE, HO_DISTANCE
from ..core.map_room import RoomSettings
from ..core.motion import DEFAULT_HORIZON_S, DEFAULT_MIN_SPEED, DEFAULT_STEPS, Motion
from ..core.nearest import SOCNAV1_MAX_OBJECTS, SOCNAV1_MAX_PEOPLE, Nearest
from ..core.room import ROOM_CLIP_M, ROOM_TOLERANCE_M, SOCNAV1_MAX_CORNERS
from ..core.scene import polygon_problem

__all__ = ["PARAMETERS", "SERVICE_POSES_BOUND", "EstimatorConfig", "ParamSpec", "validate"]

GRID_MODES = ("auto", "robot", "fixed", "map", "room")
ROBOT_POSE_SOURCES = ("pose_stamped", "pose_with_covariance", "odometry", "tf")
PEOPLE_TYPES = ("pose_array", "people_msgs", "hri", "detection3d")
OBJECT_TYPES = ("pose_array", "detection3d")
HEADING_MODES = ("robot", "min", "mean")
EXECUTORS = ("single_threaded", "multi_threaded")
ROOM_SOURCES = ("topic", "map")
_ROOMS = RoomSettings()  # the defaults of core.map_room
EVALUATIONS = ("exact", "adaptive")  # core.costmap.EVALUATIONS (kept import-free of torch)
MAX_CELLS = 1_000_000  # a larger map is a configuration mistake (and seconds per map)
ROOM_GRID_MAX_CELLS = 65_536  # grid_mode auto: a 12.8 m square room at 0.05 m (2.56 windows)


@dataclass(frozen=True)
class ParamSpec:
    """One parameter: name, default (its type is the parameter's type), documentation."""

    name: str
    default: Any
    description: str
    range: tuple[float, float] | None = None  # inclusive, numbers only
    choices: tuple[str, ...] | None = None  # strings only
    read_only: bool = False  # a change needs a restart

    @property
    def constraints(self) -> str:
        if self.choices:
            return "one of: " + ", ".join(self.choices)
        if self.range:
            return f"{self.range[0]} .. {self.range[1]}"
        return ""


#: The bound of ``poses`` in sngnn_interfaces/srv/GetCompliance.srv (``PoseStamped[<=N]``):
#: type support refuses a longer request before any Python object is built for it, in
#: the client (before sending) and in the node (test_node.py checks the two agree).
SERVICE_POSES_BOUND = 20_000

PARAMETERS: tuple[ParamSpec, ...] = (
    ParamSpec("model_path", "", "SNGNN checkpoint (.pt); '' = the model shipped with the package "
              "(or $SNGNN_MODEL)", read_only=True),
    ParamSpec("frame_id", "", "older name of global_frame (used when global_frame is ''); "
              "setting both to different frames is an error", read_only=True),
    ParamSpec("threads", 0,
              "threads scoring chunks of poses in parallel; 0 = one per core, at most 4", (0, 256),
              read_only=True),
    ParamSpec("rate_hz", 5.0, "maximum costmap rate [Hz]; a map is computed only when inputs "
              "changed", (0.1, 100.0)),
    ParamSpec("max_input_age_s", 2.0, "inputs with header.stamp older than this [s] are not used "
              "(0 = no limit; a zero stamp never ages; the room and objects never age)",
              (0.0, 86400.0)),
    ParamSpec("grid_mode", "auto", "'auto': 'room' while the node has a room whose grid has "
              "at most room_grid_max_cells cells (and room_clip_m does not cut it), else "
              "'robot'; 'robot': the grid is centred on the robot and follows it; 'fixed': "
              "corner at fixed_origin_x/y; 'map': the geometry of the latched `map` topic's "
              "info (must be in global_frame); 'room': the room polygon's bounding box, the "
              "whole room wherever the robot is (grid_width_m/height_m unused)",
              choices=GRID_MODES),
    ParamSpec("room_grid_max_cells", ROOM_GRID_MAX_CELLS, "grid_mode auto: the largest room "
              "grid [cells] used instead of the robot's window (65536: a 12.8 m square room at "
              "0.05 m); 0 = always the window", (0, MAX_CELLS)),
    ParamSpec("grid_width_m", 8.0, "grid size along x [m]", (0.01, 1000.0)),
    ParamSpec("grid_height_m", 8.0, "grid size along y [m]", (0.01, 1000.0)),
    ParamSpec("resolution", 0.05, "cell size [m/cell] (0.05 = Nav2's default)", (0.005, 10.0)),
    ParamSpec("fixed_origin_x", 0.0, "grid_mode fixed: x of the corner of cell (0, 0) [m]",
              (-1e6, 1e6)),
    ParamSpec("fixed_origin_y", 0.0, "grid_mode fixed: y of the corner of cell (0, 0) [m]",
              (-1e6, 1e6)),
    ParamSpec("heading_mode", "robot", "robot yaw at each cell: 'robot' = the robot's current "
              "yaw; 'min'/'mean' over n_headings evenly spaced yaws", choices=HEADING_MODES),
    ParamSpec("n_headings", 8, "headings per cell for heading_mode min/mean", (1, 64)),
    ParamSpec("max_cost", 99, "highest social cost published (0..100); 99 keeps every cell "
              "below Nav2's LETHAL (100 -> 254), 100 allows lethal social costs", (0, 100)),
    ParamSpec("cost_exponent", 1.0, "the published cost is 100 * (1 - compliance) ** "
              "cost_exponent: 1 is linear; 2 keeps the cost beside people and lowers the "
              "low costs far from them (docs/navigation.md)", (0.25, 4.0)),
    ParamSpec("cost_shape", "disturbing", "the published cost is 100 * s ** cost_exponent "
              "with s the chance that a SocNav1 rater calls the pose disturbing "
              "('disturbing': below the middle of the scale, given the raters' spread; the "
              "default) or s = 1 - compliance ('power': linear in the compliance) "
              "(docs/navigation.md)", choices=COST_SHAPES),
    ParamSpec("outside_room_cost", -1, "cost of cells outside the room polygon "
              "(-1 unknown, 0 free, 100 lethal)", (-1, 100)),
    ParamSpec("infer_interactions", True, "infer interactions from geometry when no explicit "
              "interactions message is in use"),
    ParamSpec("interaction_hh_distance", HH_DISTANCE, "two people closer than this [m] who "
              "face each other interact", (0.0, 20.0)),
    ParamSpec("interaction_ho_distance", HO_DISTANCE, "a person closer than this [m] to an "
              "object who faces it interacts with it", (0.0, 20.0)),
    ParamSpec("interaction_facing_deg", FACING_DEG, "half-angle [deg] of the cone around a "
              "person's yaw in which the other party must be", (0.0, 180.0)),
    ParamSpec("evaluation", "adaptive", "'exact': the network at every cell in the room; "
              "'adaptive': at a quadtree of cells refined where the map varies, the rest "
              "interpolated (error against exact measured by `sngnn accuracy`)",
              choices=EVALUATIONS),
    ParamSpec("adaptive_tolerance", 2.0, "evaluation adaptive: largest local deviation from "
              "linear [cost units 0..100] that is interpolated instead of refined (0 = score "
              "every cell; AdaptiveSettings.for_tolerance)",
              (0.0, 50.0)),
    ParamSpec("chunk", 1024, "most candidate poses per inference pass (bounds memory; scenes "
              "with many nodes use fewer)", (1, 1_000_000)),
    ParamSpec("autostart", True, "configure and activate at start-up (false: wait for a "
              "lifecycle manager, e.g. nav2_lifecycle_manager)", read_only=True),
    ParamSpec("inference_process", True, "run the network in a worker process of its own, so "
              "message handling never delays it (false: in the node's process)", read_only=True),
    ParamSpec("relevance_radius_m", 6.0, "people and objects farther than this [m] from every "
              "cell of the grid (or every pose of a service request) are left out; 0 = keep all",
              (0.0, 1000.0)),
    ParamSpec("max_people", 200, "most people in a scene: the nearest to the grid's centre (or "
              "the request's poses) are kept; 0 = no limit", (0, 100_000)),
    ParamSpec("max_objects", 50, "most objects in a scene, the nearest kept; 0 = no limit",
              (0, 100_000)),
    ParamSpec("max_room_vertices", _ROOMS.max_corners, "a room polygon with more corners is "
              "refused (a room from the map is cut to this many); 0 = no limit", (0, 100_000)),
    ParamSpec("room_corners", SOCNAV1_MAX_CORNERS, "the room is given to the network with "
              "corners on straight sides merged and, past this many (SocNav1 has at most 20), "
              "the steps within room_tolerance_m removed and the rest cut to this many, the "
              "least shaping first; 0 = the polygon as it is", (0, 100_000)),
    ParamSpec("room_polygon", "", "the room in global_frame when no `room` topic is published, "
              "in Nav2's footprint syntax '[[x, y], [x, y], ...]' [m] (a `room` message replaces "
              "it); '' = wait for the topic", read_only=True),
    ParamSpec("room_source", "topic", "where the room comes from: 'topic' = room_polygon, "
              "replaced by `room` messages; 'map' = the room the robot is in, derived from the "
              "building map on map_topic (docs/rooms.md)", choices=ROOM_SOURCES, read_only=True),
    ParamSpec("map_topic", "map", "the building map (nav_msgs/OccupancyGrid, transient local as "
              "map_server publishes it), for room_source 'map' and grid_mode 'map'",
              read_only=True),
    ParamSpec("map_subscribe_updates", False, "room_source map: also apply the partial updates "
              "on <map_topic>_updates (map_msgs/OccupancyGridUpdate, as a Nav2 StaticLayer with "
              "subscribe_to_updates); needs the map_msgs package", read_only=True),
    ParamSpec("room_door_width_m", _ROOMS.door_width_m, "room_source map: passages up to this "
              "wide [m] between walls are doorways that separate rooms", (0.0, 10.0)),
    ParamSpec("room_wall_gap_m", _ROOMS.wall_gap_m, "room_source map: a gap up to this wide "
              "[m] in one straight wall (an archway, an open kitchen) separates rooms",
              (0.0, 50.0)),
    ParamSpec("room_window_m", _ROOMS.window_m, "room_source map: the room is looked for in a "
              "square of this side [m] around the robot (bounds the work; a larger room is cut "
              "by it)", (1.0, 200.0)),
    ParamSpec("room_tolerance_m", ROOM_TOLERANCE_M, "a room of more than room_corners corners "
              "loses those within this distance [m] of the line between their neighbours (a wall "
              "traced on a map: 0.1 m is two cells at 0.05 m)", (0.0, 10.0)),
    ParamSpec("room_clip_m", ROOM_CLIP_M, "a room larger than any of SocNav1's (16.5 m across) "
              "is given to the network as its part within a square of this side [m] around the "
              "map's centre (the robot): the size of room it learned to judge (an empty hall "
              "would cost everywhere); 0 = the whole room", (0.0, 1000.0)),
    ParamSpec("nearest_people", SOCNAV1_MAX_PEOPLE, "each pose is scored with only its nearest "
              "this many people (SocNav1 has at most 20 in a scene: with more, the network "
              "underrates the person beside the robot); 0 = all", (0, 100_000), read_only=True),
    ParamSpec("nearest_objects", SOCNAV1_MAX_OBJECTS, "each pose is scored with only its "
              "nearest this many objects (SocNav1: at most 9); 0 = all", (0, 100_000),
              read_only=True),
    ParamSpec("executor", "single_threaded", "the rclpy executor of the estimator executable: "
              "'single_threaded' (measured cheapest per message) or 'multi_threaded' (2 threads)",
              choices=EXECUTORS, read_only=True),
    ParamSpec("max_service_poses", SERVICE_POSES_BOUND, "most poses in one get_compliance "
              "request; a larger one is refused at once (at most the interface's bound, "
              f"{SERVICE_POSES_BOUND}, which the type itself enforces before deserialising)",
              (1, SERVICE_POSES_BOUND)),
    # --- robot integration (issue 11): frames, trackers, robot pose, markers -------------
    ParamSpec("global_frame", "", "frame of the costmap and the scene; inputs in other frames "
              "are transformed with tf2 at their stamp; '' = adopt the first input's frame and "
              "require every input in it", read_only=True),
    ParamSpec("robot_base_frame", "base_link", "the robot's frame (robot_pose_source 'tf': "
              "global_frame -> robot_base_frame)", read_only=True),
    ParamSpec("transform_tolerance", 0.3, "when no transform at a message's stamp, use the "
              "latest one if it is at most this far from the stamp [s]", (0.0, 60.0),
              read_only=True),
    ParamSpec("robot_pose_source", "pose_stamped", "robot pose from: 'pose_stamped' "
              "(robot_pose), 'pose_with_covariance' (amcl_pose), 'odometry' (odom), 'tf' "
              "(global_frame -> robot_base_frame)", choices=ROBOT_POSE_SOURCES, read_only=True),
    ParamSpec("people_type", "pose_array", "people message: 'pose_array' (people), "
              "'people_msgs' (/people), 'hri' (/humans/persons/tracked + person_<id> tf "
              "frames), 'detection3d' (detections)", choices=PEOPLE_TYPES, read_only=True),
    ParamSpec("objects_type", "pose_array", "objects message: 'pose_array' (objects), "
              "'detection3d' (object_detections)", choices=OBJECT_TYPES, read_only=True),
    ParamSpec("track_timeout_s", 1.0, "tracked people/objects (people_msgs, hri, detection3d) "
              "not updated for this long leave the scene [s]", (0.01, 3600.0), read_only=True),
    ParamSpec("people_classes", "person", "detection3d people: class ids kept, comma-separated "
              "('' = all)"),
    ParamSpec("objects_classes", "", "detection3d objects: class ids kept, comma-separated "
              "('' = all)"),
    ParamSpec("detection_min_score", 0.5, "detection3d: hypotheses with a lower score are left "
              "out", (0.0, 1.0)),
    ParamSpec("people_min_reliability", 0.0, "people_msgs: people with a lower reliability are "
              "left out", (0.0, 1.0)),
    ParamSpec("people_yaw_from_z", False, "people_msgs: the facing yaw [rad] is in position.z "
              "(some simulators)"),
    ParamSpec("objects_yaw_from_box", True, "detection3d objects: the box orientation is the "
              "object's yaw"),
    ParamSpec("markers", False, "publish the scene as a visualization_msgs/MarkerArray on "
              "social_markers with each map"),
    # --- walking people (issue 24; docs/node.md "Walking people") ------------------------
    ParamSpec("motion_horizon_s", DEFAULT_HORIZON_S, "people walking with a known velocity "
              "also cost where they will be over this horizon [s] (predicted person nodes); "
              "0 = off", (0.0, 10.0)),
    ParamSpec("motion_steps", DEFAULT_STEPS, "predicted person nodes per walking person, "
              "evenly spaced over the horizon", (1, 10)),
    ParamSpec("motion_min_speed", DEFAULT_MIN_SPEED, "people slower than this [m/s] are "
              "standing (scored exactly as without velocities)", (0.0, 10.0)),
)

_SPECS = {s.name: s for s in PARAMETERS}


@dataclass(frozen=True)
class EstimatorConfig:
    """The node's settings (see `PARAMETERS` for meanings and units)."""

    model_path: str = ""
    frame_id: str = ""
    threads: int = 0
    rate_hz: float = 5.0
    max_input_age_s: float = 2.0
    grid_mode: str = "auto"
    room_grid_max_cells: int = ROOM_GRID_MAX_CELLS
    grid_width_m: float = 8.0
    grid_height_m: float = 8.0
    resolution: float = 0.05
    fixed_origin_x: float = 0.0
    fixed_origin_y: float = 0.0
    heading_mode: str = "robot"
    n_headings: int = 8
    max_cost: int = 99
    cost_exponent: float = 1.0
    cost_shape: str = "disturbing"
    outside_room_cost: int = -1
    infer_interactions: bool = True
    interaction_hh_distance: float = HH_DISTANCE
    interaction_ho_distance: float = HO_DISTANCE
    interaction_facing_deg: float = FACING_DEG
    evaluation: str = "adaptive"
    adaptive_tolerance: float = 2.0
    chunk: int = 1024
    autostart: bool = True
    inference_process: bool = True
    relevance_radius_m: float = 6.0
    max_people: int = 200
    max_objects: int = 50
    max_room_vertices: int = _ROOMS.max_corners
    room_corners: int = SOCNAV1_MAX_CORNERS
    room_polygon: str = ""
    room_tolerance_m: float = ROOM_TOLERANCE_M
    room_clip_m: float = ROOM_CLIP_M
    room_source: str = "topic"
    map_topic: str = "map"
    map_subscribe_updates: bool = False
    room_door_width_m: float = _ROOMS.door_width_m
    room_wall_gap_m: float = _ROOMS.wall_gap_m
    room_window_m: float = _ROOMS.window_m
    nearest_people: int = SOCNAV1_MAX_PEOPLE
    nearest_objects: int = SOCNAV1_MAX_OBJECTS
    executor: str = "single_threaded"
    max_service_poses: int = SERVICE_POSES_BOUND
    # robot integration (issue 11)
    global_frame: str = ""
    robot_base_frame: str = "base_link"
    transform_tolerance: float = 0.3
    robot_pose_source: str = "pose_stamped"
    people_type: str = "pose_array"
    objects_type: str = "pose_array"
    track_timeout_s: float = 1.0
    people_classes: str = "person"
    objects_classes: str = ""
    detection_min_score: float = 0.5
    people_min_reliability: float = 0.0
    people_yaw_from_z: bool = False
    objects_yaw_from_box: bool = True
    markers: bool = False
    # walking people (issue 24)
    motion_horizon_s: float = DEFAULT_HORIZON_S
    motion_steps: int = DEFAULT_STEPS
    motion_min_speed: float = DEFAULT_MIN_SPEED

    @classmethod
    def from_values(cls, values: dict[str, Any]) -> EstimatorConfig:
        """Build and validate; `ValueError` with the reason when a value is bad."""
        reason = validate(values)
        if reason:
            raise ValueError(reason)
        return cls(**{f.name: values[f.name] for f in fields(cls) if f.name in values})

    @property
    def target_frame(self) -> str:
        """The scene's frame: global_frame, else its older name frame_id ('' = adopt the first)."""
        return (self.global_frame or self.frame_id).strip().lstrip("/")

    @property
    def motion(self) -> Motion:
        """How walking people enter the scored scene (`sngnn_ros.core.motion`)."""
        return Motion(self.motion_horizon_s, self.motion_steps, self.motion_min_speed)

    @property
    def nearest(self) -> Nearest:
        """How many people and objects the network sees at one pose (`sngnn_ros.core.nearest`)."""
        return Nearest(self.nearest_people, self.nearest_objects)

    @property
    def room_points(self) -> NDArray[np.float64] | None:
        """The configured room (`room_polygon`, in `target_frame`), or None: the topic's."""
        return parse_polygon(self.room_polygon) if self.room_polygon.strip() else None

    @property
    def room_settings(self) -> RoomSettings:
        """How room_source 'map' finds the robot's room (`sngnn_ros.core.map_room`)."""
        return RoomSettings(window_m=self.room_window_m, door_width_m=self.room_door_width_m,
                            wall_gap_m=self.room_wall_gap_m, max_corners=self.max_room_vertices,
                            tolerance_m=self.room_tolerance_m)

    @property
    def needs_tf(self) -> bool:
        """Whether this configuration cannot work without tf2 (robot pose from tf, ROS4HRI)."""
        return self.robot_pose_source == "tf" or self.people_type == "hri"

    @property
    def needs_robot(self) -> bool:
        """Whether a map can only be made once the robot pose is known."""
        return self.grid_mode in ("robot", "auto") or self.heading_mode == "robot" \
            or self.room_source == "map"

    @property
    def grid_cells(self) -> tuple[int, int]:
        """(width, height) in cells."""
        return (max(1, round(self.grid_width_m / self.resolution)),
                max(1, round(self.grid_height_m / self.resolution)))


def _check_one(spec: ParamSpec, value: Any) -> str | None:
    kind = type(spec.default)
    if kind is float:
        ok = isinstance(value, (int, float)) and not isinstance(value, bool)
    else:
        ok = isinstance(value, kind) and (kind is bool or not isinstance(value, bool))
    if not ok:
        return f"{spec.name} must be a {kind.__name__}, got {value!r}"
    if kind in (int, float):
        if not math.isfinite(value):
            return f"{spec.name} must be finite, got {value}"
        if spec.range and not spec.range[0] <= value <= spec.range[1]:
            return f"{spec.name}={value} is outside {spec.range[0]}..{spec.range[1]}"
    if spec.choices and value not in spec.choices:
        return f"{spec.name}={value!r} is not one of {', '.join(spec.choices)}"
    return None


def parse_polygon(text: str) -> NDArray[np.float64]:
    """(M, 2) points of a polygon in Nav2's footprint syntax, '[[x, y], [x, y], ...]' [m].

    Raises:
        ValueError: not that syntax, a non-finite point, fewer than 3 distinct corners,
            or zero area.
    """
    try:
        pts = np.array(json.loads(text), dtype=np.float64)
    except (json.JSONDecodeError, TypeError, ValueError) as exc:
        raise ValueError(f"not a list of [x, y] points: {text!r}") from exc
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise ValueError(f"not a list of [x, y] points: {text!r}")
    problem = polygon_problem(pts)  # what a `room` message is checked for, too
    if problem is not None:
        raise ValueError(problem)
    return pts


def validate(values: dict[str, Any]) -> str | None:
    """The reason `values` (name -> value, all parameters or a subset) are unusable, or None."""
    for name, value in values.items():
        spec = _SPECS.get(name)
        if spec is None:
            return f"unknown parameter {name!r}"
        reason = _check_one(spec, value)
        if reason:
            return reason
    merged = {s.name: s.default for s in PARAMETERS} | dict(values)
    g, f = (str(merged[k]).strip().lstrip("/") for k in ("global_frame", "frame_id"))
    if g and f and g != f:
        return (f"global_frame '{g}' and its older name frame_id '{f}' differ: set only "
                "global_frame")
    if str(merged["room_polygon"]).strip():
        try:
            parse_polygon(str(merged["room_polygon"]))
        except ValueError as exc:
            return f"room_polygon: {exc}"
        if not (g or f):
            return "room_polygon needs global_frame: the frame its points are in"
        if merged["room_source"] == "map":
            return "room_polygon and room_source 'map' exclude each other: give one room source"
    if not str(merged["map_topic"]).strip():
        return "map_topic must name a topic"
    w = merged["grid_width_m"] / merged["resolution"]
    h = merged["grid_height_m"] / merged["resolution"]
    if w * h > MAX_CELLS:
        return (f"grid of {merged['grid_width_m']} x {merged['grid_height_m']} m at "
                f"{merged['resolution']} m/cell has {w * h:.0f} cells, more than {MAX_CELLS}")
    return None
