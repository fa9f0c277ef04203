"""JSON schemas of the flight log's channels: the Foxglove message types and the stack's own.

MCAP channels carry JSON (message encoding ``json``) described by JSON Schema (schema
encoding ``jsonschema``). The Foxglove types (``foxglove.*``) follow the field names and
layouts the Foxglove and Lichtblick viewers expect for their 3D, image, plot and log
panels: times are ``{"sec", "nsec"}`` objects, bytes are base64 strings, enums are
integers, and every field is required. The stack's own types (``cfnav.*``) follow the
same rules (no ``null`` types, which the viewers do not parse).
"""

from __future__ import annotations

from typing import Any

Schema = dict[str, Any]

NUMBER: Schema = {"type": "number"}
INTEGER: Schema = {"type": "integer"}
COUNT: Schema = {"type": "integer", "minimum": 0}
STRING: Schema = {"type": "string"}
BOOLEAN: Schema = {"type": "boolean"}
BYTES: Schema = {"type": "string", "contentEncoding": "base64"}


def array(items: Schema, length: int | None = None) -> Schema:
    """An array of ``items``, of exactly ``length`` if given."""
    schema: Schema = {"type": "array", "items": items}
    if length is not None:
        schema.update(minItems=length, maxItems=length)
    return schema


def record(title: str, description: str = "", **properties: Schema) -> Schema:
    """An object whose ``properties`` are all required."""
    schema: Schema = {"title": title, "type": "object", "properties": properties}
    if description:
        schema["description"] = description
    schema["required"] = list(properties)
    return schema


def enum(description: str, *names: str) -> Schema:
    """An integer enum: ``names[i]`` is value ``i``."""
    return {
        "description": description,
        "oneOf": [{"title": name, "const": value} for value, name in enumerate(names)],
    }


TIME: Schema = {
    "title": "time",
    "type": "object",
    "properties": {
        "sec": {"type": "integer", "minimum": 0},
        "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999},
    },
}
DURATION: Schema = {
    "title": "duration",
    "type": "object",
    "properties": {
        "sec": INTEGER,
        "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999},
    },
}
VECTOR3 = record("foxglove.Vector3", x=NUMBER, y=NUMBER, z=NUMBER)
POINT3 = record("foxglove.Point3", x=NUMBER, y=NUMBER, z=NUMBER)
QUATERNION = record("foxglove.Quaternion", x=NUMBER, y=NUMBER, z=NUMBER, w=NUMBER)
POSE = record("foxglove.Pose", position=VECTOR3, orientation=QUATERNION)
COLOR = record("foxglove.Color", r=NUMBER, g=NUMBER, b=NUMBER, a=NUMBER)
KEY_VALUE = record("foxglove.KeyValuePair", key=STRING, value=STRING)

COMPRESSED_IMAGE = record(
    "foxglove.CompressedImage",
    "A compressed image (jpeg or png)",
    timestamp=TIME,
    frame_id=STRING,
    data=BYTES,
    format=STRING,
)
CAMERA_CALIBRATION = record(
    "foxglove.CameraCalibration",
    "Pinhole camera model of the images on the sibling image topic",
    timestamp=TIME,
    frame_id=STRING,
    width=COUNT,
    height=COUNT,
    distortion_model=STRING,
    D=array(NUMBER),
    K=array(NUMBER, 9),
    R=array(NUMBER, 9),
    P=array(NUMBER, 12),
)
POSE_IN_FRAME = record(
    "foxglove.PoseInFrame", "A pose in a frame", timestamp=TIME, frame_id=STRING, pose=POSE
)
FRAME_TRANSFORM = record(
    "foxglove.FrameTransform",
    "The child frame's origin and orientation in the parent frame",
    timestamp=TIME,
    parent_frame_id=STRING,
    child_frame_id=STRING,
    translation=VECTOR3,
    rotation=QUATERNION,
)
LOG = record(
    "foxglove.Log",
    "A log line",
    timestamp=TIME,
    level=enum("Log level", "UNKNOWN", "DEBUG", "INFO", "WARNING", "ERROR", "FATAL"),
    message=STRING,
    name=STRING,
    file=STRING,
    line=COUNT,
)
_ARROW = record(
    "foxglove.ArrowPrimitive",
    pose=POSE,
    shaft_length=NUMBER,
    shaft_diameter=NUMBER,
    head_length=NUMBER,
    head_diameter=NUMBER,
    color=COLOR,
)
_CUBE = record("foxglove.CubePrimitive", pose=POSE, size=VECTOR3, color=COLOR)
_SPHERE = record("foxglove.SpherePrimitive", pose=POSE, size=VECTOR3, color=COLOR)
_CYLINDER = record(
    "foxglove.CylinderPrimitive",
    pose=POSE,
    size=VECTOR3,
    bottom_scale=NUMBER,
    top_scale=NUMBER,
    color=COLOR,
)
_LINE = record(
    "foxglove.LinePrimitive",
    type=enum("Line type", "LINE_STRIP", "LINE_LOOP", "LINE_LIST"),
    pose=POSE,
    thickness=NUMBER,
    scale_invariant=BOOLEAN,
    points=array(POINT3),
    color=COLOR,
    colors=array(COLOR),
    indices=array(COUNT),
)
_TRIANGLES = record(
    "foxglove.TriangleListPrimitive",
    pose=POSE,
    points=array(POINT3),
    color=COLOR,
    colors=array(COLOR),
    indices=array(COUNT),
)
_TEXT = record(
    "foxglove.TextPrimitive",
    pose=POSE,
    billboard=BOOLEAN,
    font_size=NUMBER,
    scale_invariant=BOOLEAN,
    color=COLOR,
    text=STRING,
)
_MODEL = record(
    "foxglove.ModelPrimitive",
    pose=POSE,
    scale=VECTOR3,
    color=COLOR,
    override_color=BOOLEAN,
    url=STRING,
    media_type=STRING,
    data=BYTES,
)
_ENTITY = record(
    "foxglove.SceneEntity",
    timestamp=TIME,
    frame_id=STRING,
    id=STRING,
    lifetime=DURATION,
    frame_locked=BOOLEAN,
    metadata=array(KEY_VALUE),
    arrows=array(_ARROW),
    cubes=array(_CUBE),
    spheres=array(_SPHERE),
    cylinders=array(_CYLINDER),
    lines=array(_LINE),
    triangles=array(_TRIANGLES),
    texts=array(_TEXT),
    models=array(_MODEL),
)
_DELETION = record(
    "foxglove.SceneEntityDeletion",
    timestamp=TIME,
    type=enum("Deletion type", "MATCHING_ID", "ALL"),
    id=STRING,
)
SCENE_UPDATE = record(
    "foxglove.SceneUpdate",
    "Scene entities to add or replace, and deletions",
    deletions=array(_DELETION),
    entities=array(_ENTITY),
)

VECTOR = array(NUMBER, 3)
WAYPOINT = record("cfnav.Waypoint", position_m=VECTOR, yaw_rad=NUMBER)
POLICY_STEP = record(
    "cfnav.PolicyStep",
    "One decision: the policy's inputs (heading frame), its waypoint before and after the "
    "view-cone clip, and the world-frame target planned to",
    timestamp=TIME,
    policy=STRING,
    goal_heading_m=VECTOR,
    velocity_heading_mps=VECTOR,
    yaw_rate_radps=NUMBER,
    proposed=WAYPOINT,
    clipped=WAYPOINT,
    turn_in_place=BOOLEAN,
    target_world=array(NUMBER, 4),
    latency_ms=NUMBER,
)
PLAN = record(
    "cfnav.Plan",
    "A planned trajectory: polynomial pieces in x, y, z, yaw (coefficients low order "
    "first, time from the piece's start) and a sampled path",
    timestamp=TIME,
    durations_s=array(NUMBER),
    coefficients=array(array(array(NUMBER))),
    path_t_s=array(NUMBER),
    path_m=array(array(NUMBER, 3)),
)
SETPOINT = record(
    "cfnav.Setpoint",
    "A full-state setpoint sent to the vehicle (world frame)",
    timestamp=TIME,
    position_m=VECTOR,
    velocity_mps=VECTOR,
    acceleration_mps2=VECTOR,
    quat_xyzw=array(NUMBER, 4),
    body_rates_radps=VECTOR,
)
TELEMETRY = record(
    "cfnav.Telemetry",
    "The vehicle's telemetry: battery, supervisor flags, radio link quality (percent)",
    timestamp=TIME,
    battery_v=NUMBER,
    supervisor_info=COUNT,
    link_quality_pct=NUMBER,
)
LOOP_TIMING = record(
    "cfnav.LoopTiming",
    "Setpoint loop timing over the last window: ticks, gaps, overruns, stage latencies",
    timestamp=TIME,
    window_s=NUMBER,
    ticks=COUNT,
    gap_max_ms=NUMBER,
    overruns=COUNT,
    stage_ms=array(record("cfnav.StageLatency", stage=STRING, median=NUMBER, max=NUMBER)),
)
CHECK_RESULT = record(
    "cfnav.CheckResult",
    "One preflight check: its name, whether it passed and why",
    timestamp=TIME,
    check=STRING,
    passed=BOOLEAN,
    detail=STRING,
)
OUTCOME = record(
    "cfnav.Outcome",
    "How the flight ended, and the whole record sim.fly --json writes (as JSON text)",
    timestamp=TIME,
    outcome=STRING,
    success=BOOLEAN,
    record_json=STRING,
)

SCHEMAS: dict[str, Schema] = {
    schema["title"]: schema
    for schema in (
        COMPRESSED_IMAGE,
        CAMERA_CALIBRATION,
        POSE_IN_FRAME,
        FRAME_TRANSFORM,
        LOG,
        SCENE_UPDATE,
        POLICY_STEP,
        PLAN,
        SETPOINT,
        TELEMETRY,
        LOOP_TIMING,
        CHECK_RESULT,
        OUTCOME,
    )
}
"""Every channel schema by name."""
