"""Planar navigation for the expert's base: furniture and the robot's base footprint as oriented rectangles in the
odometry frame (separating-axis test on rectangles inflated by a margin), and a route planner that turns in place
and drives straight between the corners of the inflated obstacles (a visibility graph, Dijkstra)."""

from __future__ import annotations

import heapq
import itertools
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from tasks.pose2 import Pose2

F64 = NDArray[np.float64]

#: The RB-Y1M base's collision footprint in its own frame (measured on the model's collision hulls:
#: x -0.389..0.348, y -0.374..0.274 m), made symmetric in y.
BASE_X = (-0.39, 0.35)
BASE_HALF_Y = 0.375


@dataclass(frozen=True)
class Rect:
    """An oriented rectangle: centre pose and half extents (m); ``clearance`` overrides the margin a base must
    keep from it (e.g. a low bin the hands reach over)."""

    pose: Pose2
    half_x: float
    half_y: float
    clearance: float | None = None

    def corners(self, margin: float = 0.0) -> F64:
        hx, hy = self.half_x + margin, self.half_y + margin
        return np.array([self.pose.point(sx * hx, sy * hy) for sx, sy in ((1, 1), (1, -1), (-1, -1), (-1, 1))])

    def axes(self) -> F64:
        c, s = math.cos(self.pose.yaw), math.sin(self.pose.yaw)
        return np.array([[c, s], [-s, c]])


def base_rect(base: Pose2) -> Rect:
    cx = 0.5 * (BASE_X[0] + BASE_X[1])
    centre = base.compose(Pose2(cx, 0.0, 0.0))
    return Rect(centre, 0.5 * (BASE_X[1] - BASE_X[0]), BASE_HALF_Y)


def overlap(a: Rect, b: Rect, margin: float = 0.0) -> bool:
    """Do the two rectangles, ``a`` inflated by ``margin``, intersect?"""
    ca, cb = a.corners(margin), b.corners()
    for axis in (*a.axes(), *b.axes()):
        pa, pb = ca @ axis, cb @ axis
        if pa.max() < pb.min() or pb.max() < pa.min():
            return False
    return True


def base_clear(base: Pose2, obstacles: list[Rect], margin: float) -> bool:
    return bool(poses_clear([base], obstacles, margin).all())


def poses_clear(bases: list[Pose2], obstacles: list[Rect], margin: float) -> np.ndarray:
    """For each base pose: is its footprint, inflated by ``margin`` (or an obstacle's own ``clearance``), clear
    of every obstacle? Separating-axis test, vectorised over the poses."""
    b = np.asarray(bases, dtype=np.float64).reshape(-1, 3)
    c, s = np.cos(b[:, 2]), np.sin(b[:, 2])
    ax = np.stack([np.stack([c, s], -1), np.stack([-s, c], -1)], 1)  # (N, 2 axes, 2)
    cx = 0.5 * (BASE_X[0] + BASE_X[1])
    centre = b[:, :2] + cx * ax[:, 0]
    half = np.array([0.5 * (BASE_X[1] - BASE_X[0]), BASE_HALF_Y])
    signs = np.array([[1, 1], [1, -1], [-1, -1], [-1, 1]], dtype=np.float64)
    ok = np.ones(len(b), dtype=bool)
    for o in obstacles:
        m = margin if o.clearance is None else o.clearance
        hb = half + m
        base_c = centre[:, None, :] + np.einsum("kj,nji->nki", signs * hb, ax)  # (N, 4, 2)
        obs_c = o.corners()  # (4, 2)
        axes = np.concatenate([ax, np.broadcast_to(o.axes(), (len(b), 2, 2))], 1)  # (N, 4, 2)
        pb = np.einsum("nki,nai->nak", base_c, axes)  # (N, 4 axes, 4 corners)
        po = np.einsum("ki,nai->nak", obs_c, axes)
        separated = (pb.max(-1) < po.min(-1)) | (po.max(-1) < pb.min(-1))
        ok &= separated.any(-1)
    return ok


def path_clear(a: Pose2, b: Pose2, obstacles: list[Rect], margin: float, step_m: float = 0.05) -> bool:
    """Every pose on the straight line and shortest turn from ``a`` to ``b`` is clear."""
    d = math.hypot(b.x - a.x, b.y - a.y) + 0.4 * abs(math.remainder(b.yaw - a.yaw, 2 * math.pi))
    n = max(2, math.ceil(d / step_m) + 1)
    return bool(poses_clear([a.interp(b, s) for s in np.linspace(0.0, 1.0, n)], obstacles, margin).all())


#: The base footprint's circumradius about its origin (the rectangle's farthest corner).
BASE_RADIUS = math.hypot(max(-BASE_X[0], BASE_X[1]), BASE_HALF_Y)
TURN_COST_M_PER_RAD = 0.3


PathCache = dict[tuple[float, ...], bool]


def _clear(a: Pose2, b: Pose2, obstacles: list[Rect], margin: float, cache: PathCache | None) -> bool:
    """``path_clear`` memoised in ``cache`` (for one obstacle set and margin)."""
    if cache is None:
        return path_clear(a, b, obstacles, margin)
    key = (round(a.x, 4), round(a.y, 4), round(a.yaw, 4), round(b.x, 4), round(b.y, 4), round(b.yaw, 4))
    hit = cache.get(key)
    if hit is None:
        hit = cache[key] = path_clear(a, b, obstacles, margin)
    return hit


def route(
    start: Pose2, goal: Pose2, obstacles: list[Rect], margin: float, cache: PathCache | None = None
) -> list[Pose2]:
    """Base poses from ``start`` to ``goal`` (both included): turn in place toward the next point, drive straight,
    ...; for the last leg turn to the goal's yaw and slide in. Direct (turning while driving) if that is clear,
    else via the corners of the obstacles inflated by the base's radius. ``ValueError`` if nothing is clear."""
    if _clear(start, goal, obstacles, margin, cache):
        return [start, goal]
    pts = [(start.x, start.y), (goal.x, goal.y)]
    for back in (0.3, 0.6, 1.0):  # an approach corridor: straight into the goal along its heading
        p = goal.compose(Pose2(-back, 0.0, 0.0))
        pts.append((p.x, p.y))
    for o in obstacles:
        for r in (BASE_HALF_Y + margin + 0.03, BASE_RADIUS + margin + 0.02):
            pts.extend((float(c[0]), float(c[1])) for c in o.corners(r))
    n = len(pts)

    def heading(i: int, j: int) -> float:
        return math.atan2(pts[j][1] - pts[i][1], pts[j][0] - pts[i][0])

    def pose(i: int, yaw: float) -> Pose2:
        return Pose2(pts[i][0], pts[i][1], yaw)

    # state: (node, yaw on arrival); edges turn in place at the node, then drive to the next one.
    best: dict[int, float] = {0: 0.0}
    prev: dict[int, tuple[int, float]] = {}
    arrive_yaw: dict[int, float] = {0: start.yaw}
    queue = [(0.0, 0)]
    done: set[int] = set()
    while queue:
        cost, i = heapq.heappop(queue)
        if i in done:
            continue
        done.add(i)
        if i == 1:
            break
        yaw_i = arrive_yaw[i]
        for j in range(1, n):
            if j in done or j == i:
                continue
            # the last leg turns to the goal's yaw first and slides in (the base is holonomic)
            h = goal.yaw if j == 1 else heading(i, j)
            turned = pose(i, h)
            if not (
                _clear(pose(i, yaw_i), turned, obstacles, margin, cache)
                and _clear(turned, pose(j, h), obstacles, margin, cache)
            ):
                continue
            c = cost + math.dist(pts[i], pts[j]) + TURN_COST_M_PER_RAD * abs(math.remainder(h - yaw_i, 2 * math.pi))
            if c < best.get(j, math.inf):
                best[j] = c
                prev[j] = (i, h)
                arrive_yaw[j] = h
                heapq.heappush(queue, (c, j))
    if 1 not in prev:
        raise ValueError(f"no clear route from {start} to {goal}")
    chain = []
    j = 1
    while j != 0:
        i, h = prev[j]
        chain.append((i, j, h))
        j = i
    out = [start]
    for i, j, h in reversed(chain):
        out.append(pose(i, h))  # turn at i
        out.append(pose(j, h))  # drive to j
    out.append(goal)
    return _dedupe(out)


def _dedupe(poses: list[Pose2]) -> list[Pose2]:
    out = [poses[0]]
    for p in poses[1:]:
        q = out[-1]
        if math.hypot(p.x - q.x, p.y - q.y) > 1e-6 or abs(math.remainder(p.yaw - q.yaw, 2 * math.pi)) > 1e-6:
            out.append(p)
    return out


def route_cost(legs: list[Pose2]) -> float:
    """Travel (m) plus TURN_COST_M_PER_RAD per radian turned."""
    cost = 0.0
    for a, b in itertools.pairwise(legs):
        cost += math.hypot(b.x - a.x, b.y - a.y) + TURN_COST_M_PER_RAD * abs(math.remainder(b.yaw - a.yaw, 2 * math.pi))
    return cost
