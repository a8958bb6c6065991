"""Collision bits shared by every MuJoCo world of the tasks (the robot sim's and the simulated human's).

Robot geoms (and a simulated human's finger pads) keep the model's contype 1 / conaffinity 0: no self-collision,
but they touch scene objects. The floor uses bit 2 only, so it never touches the robot (which cannot leave it).
Scene objects use both bits and touch the robot, the floor and each other.
"""

from __future__ import annotations

ROBOT_CONTYPE = 1
ROBOT_CONAFFINITY = 0
FLOOR_BITS = 2
OBJECT_BITS = 3

__all__ = ["FLOOR_BITS", "OBJECT_BITS", "ROBOT_CONAFFINITY", "ROBOT_CONTYPE"]
