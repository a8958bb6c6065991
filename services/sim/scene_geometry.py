"""The scene as shapes, for viewers (``SceneStatus.geoms`` and ``SceneStatus.bodies``).

Every visible primitive geom of the bodies outside the robot (the world body included) becomes a ``SceneGeom`` in
its body's frame; body poses in odometry go with each status, so a viewer draws the layout and moving objects.
Planes and shapes larger than ``MAX_HALF_M`` are left out: they are floors (the light render profile draws each
plane as a 40 m box), and a viewer has its own ground.
"""

from __future__ import annotations

import mujoco
import numpy as np

from common.geometry import quat_normalize
from common.schemas import SceneGeom

MAX_HALF_M = 5.0
_KINDS = {
    mujoco.mjtGeom.mjGEOM_BOX: "box",
    mujoco.mjtGeom.mjGEOM_SPHERE: "sphere",
    mujoco.mjtGeom.mjGEOM_CAPSULE: "capsule",
    mujoco.mjtGeom.mjGEOM_ELLIPSOID: "ellipsoid",
    mujoco.mjtGeom.mjGEOM_CYLINDER: "cylinder",
}


def body_name(model: mujoco.MjModel, body: int) -> str:
    return mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, body) or f"body_{body}"


def scene_shapes(model: mujoco.MjModel, robot_bodies: np.ndarray) -> tuple[list[SceneGeom], tuple[int, ...]]:
    """The shapes of every non-robot body and the ids of the bodies they belong to."""
    robot = {int(b) for b in robot_bodies}
    shapes: list[SceneGeom] = []
    bodies: list[int] = []
    for g in range(model.ngeom):
        b = int(model.geom_bodyid[g])
        kind = _KINDS.get(int(model.geom_type[g]))
        if b in robot or kind is None:
            continue
        mat = int(model.geom_matid[g])
        rgba = np.asarray(model.mat_rgba[mat] if mat >= 0 else model.geom_rgba[g], dtype=np.float64)
        if rgba[3] <= 0.0 or float(np.max(model.geom_size[g])) > MAX_HALF_M:
            continue
        pose = np.concatenate([model.geom_pos[g], quat_normalize(model.geom_quat[g])])
        shapes.append(SceneGeom(body=body_name(model, b), kind=kind, size=model.geom_size[g], pose=pose, rgba=rgba))  # type: ignore[arg-type]
        if b not in bodies:
            bodies.append(b)
    return shapes, tuple(bodies)


def body_poses(model: mujoco.MjModel, data: mujoco.MjData, bodies: tuple[int, ...]) -> dict[str, np.ndarray]:
    """Pose (x y z qw qx qy qz) in odometry of each body, from the last forward pass."""
    return {
        body_name(model, b): np.concatenate([data.xpos[b], quat_normalize(data.xquat[b])]).astype(np.float64)
        for b in bodies
    }
