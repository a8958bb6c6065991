"""Entity paths and the timeline of everything the viewer logs (one place: drawer, blueprint and tests use these).

``world`` is the robot's odometry frame (z up). Cameras are pinhole entities under ``world/cams/<cam>`` (their
images sit on the image plane in 3D and fill the 2D views). Plots live under ``plots``, events under ``events``.
"""

from __future__ import annotations

#: Robot clock (capture / stamp times of the messages), as a duration since the clock's zero.
TIMELINE = "robot_time"
#: Dataset episodes: the step index at 60 Hz (a sequence timeline) beside ``TIMELINE``.
STEP_TIMELINE = "step"

WORLD = "world"
ROBOT = "world/robot"
BASE_PATH = "world/base_path"
TCP = "world/tcp"  # measured TCP frames: world/tcp/left, world/tcp/right
SCENE = "world/scene"
CAMS = "world/cams"
HEAD_POINTS = "world/head_points"  # .../scene (kept, RGB) and .../arm_masked
TARGETS = "world/targets"  # WBC target TCP frames (left, right) and look_at
GAZE = "world/gaze"  # ray from the head to the look-at point
CHUNK = "world/chunk"  # the whole action chunk: left, right, look_at trajectories
PATHS = "world/paths"  # dataset: head, left, right trajectories
PLOTS = "plots"
EVENTS = "events"

SIDES = ("left", "right")
DEFAULT_CAMERAS = ("head", "wrist_left", "wrist_right")


def cam(camera_id: str) -> str:
    return f"{CAMS}/{camera_id}"


def cam_image(camera_id: str) -> str:
    return f"{CAMS}/{camera_id}/image"


def robot_body(body: str) -> str:
    return f"{ROBOT}/{body}"


def health_metric(service: str, metric: str) -> str:
    return f"{PLOTS}/health/{service}/{metric}"
