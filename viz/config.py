"""What the viewer draws and how often (shared by the live service and the offline tools; imports no rerun)."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field


class DrawConfig(BaseModel):
    """Rates are per second of robot time (capture times), so a live run and its recording look the same."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    cameras: tuple[str, ...] = Field(
        default=("head", "wrist_left", "wrist_right"), description="camera ids whose RGB streams are drawn"
    )
    jpeg_quality: int = Field(
        default=80, ge=0, le=100, description="images are JPEG-compressed at this quality; 0 logs raw pixels (~20x)"
    )
    image_hz: float = Field(default=10.0, gt=0, description="most images per camera per second")
    points_hz: float = Field(default=5.0, gt=0, description="most head point clouds per second")
    state_hz: float = Field(default=20.0, gt=0, description="most robot poses (meshes, TCPs, widths) per second")
    points_grid: int = Field(
        default=64, ge=4, le=512, description="the head pointmap is drawn as grid x grid points (nearest pixels)"
    )
    arm_mask: bool = Field(default=True, description="mark head points the policy's arm mask drops")
    robot: bool = Field(default=True, description="draw the robot from the MJCF meshes at the measured state")
    mjcf: str | None = Field(default=None, description="RB-Y1M MJCF (default: $HOMMI_RBY1_MJCF or menagerie)")
    mesh_keep: float = Field(
        default=0.3, gt=0, le=1, description="share of the robot's mesh triangles drawn (quadric decimation)"
    )
    base_path_points: int = Field(default=4000, ge=2, description="the base path keeps this many points")
    base_path_step_m: float = Field(default=0.01, gt=0, description="a base path point every this many metres")
    image_plane_m: float = Field(default=0.15, gt=0, description="distance of the camera image planes in 3D (m)")
    max_pose_gap_ms: float = Field(
        default=100.0, gt=0, description="a frame is placed in 3D only with a robot state this close to its capture"
    )
