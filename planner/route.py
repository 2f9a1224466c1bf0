"""A global route around circular obstacles: intermediate goals for the DWA.

A visibility graph over polygons circumscribing the inflated circles
(radius = obstacle radius + clearance_m), searched with A* and built lazily
(the segments from a node are tested only when the node is expanded).  A
circumscribed polygon's edges stay outside its circle, so every route leg
keeps clearance_m from every obstacle edge.  The DWA then handles what the
route ignores: moving obstacles and the vessel's dynamics.

Frame: x north (m), y east (m).  A goal inside an obstacle (closer than
hard_clearance_m to its edge) or enclosed by obstacles gives
``Route(reachable=False, reason=...)``.  When the start or the goal lies in
the inflation margin of a circle (but outside the hard clearance), that
circle is shrunk to just exclude it, so the route can leave or approach.
"""
from __future__ import annotations

import heapq
import logging
import math
from dataclasses import dataclass

import numpy as np

logger = logging.getLogger(__name__)

_SHRINK = 1.0 - 1e-6        # a circle containing the start or goal shrinks to this fraction of its distance
_TANGENT_TOL_M = 1e-6       # a segment touching a circle (polygon edges) is clear


@dataclass(frozen=True)
class Route:
    """Waypoints (x_m, y_m) from the start (excluded) to the goal (last), or why there is none."""

    reachable: bool
    waypoints: tuple[tuple[float, float], ...]
    length_m: float
    reason: str


def segments_clear(p_xy: np.ndarray, q_xy: np.ndarray, centres: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """Which segments p -> q miss every circle. p (2,), q (M, 2), centres (K, 2), radii (K,) -> (M,) bool.

    Touching (within _TANGENT_TOL_M) counts as clear.  Circles that contain
    p are shrunk to p's distance, so a segment leaving a circle is clear
    while one going deeper is not.
    """
    q = np.atleast_2d(np.asarray(q_xy, dtype=float))
    if len(centres) == 0:
        return np.ones(len(q), dtype=bool)
    p = np.asarray(p_xy, dtype=float)
    f = centres - p                                              # (K, 2)
    dist_p = np.sqrt((f * f).sum(axis=1))
    r = np.minimum(radii, dist_p)                                # shrink circles containing p
    d = q - p                                                    # (M, 2)
    dd = (d * d).sum(axis=1)                                     # (M,)
    proj = d @ f.T                                               # (M, K)
    t = np.clip(proj / np.where(dd > 0.0, dd, 1.0)[:, None], 0.0, 1.0)
    cx = p[0] + t * d[:, 0:1] - centres[None, :, 0]
    cy = p[1] + t * d[:, 1:2] - centres[None, :, 1]
    lim = np.maximum(r - _TANGENT_TOL_M, 0.0)
    clear: np.ndarray = np.all(cx * cx + cy * cy >= (lim * lim)[None, :], axis=1)
    return clear


def segment_clear(p_xy: tuple[float, float], q_xy: tuple[float, float], centres: np.ndarray,
                  radii: np.ndarray) -> bool:
    """One segment p -> q against circles (K, 2), (K,); see segments_clear."""
    return bool(segments_clear(np.asarray(p_xy, dtype=float), np.asarray([q_xy], dtype=float),
                               centres, radii)[0])


def _path_length(start: tuple[float, float], points: list[tuple[float, float]]) -> float:
    total = 0.0
    prev = start
    for pt in points:
        total += math.hypot(pt[0] - prev[0], pt[1] - prev[1])
        prev = pt
    return total


def plan_route(start_xy: tuple[float, float], goal_xy: tuple[float, float], obstacles: np.ndarray,
               clearance_m: float, *, hard_clearance_m: float = 0.0, polygon_sides: int = 16) -> Route:
    """Shortest polygonal route keeping clearance_m from the obstacles' edges.

    obstacles: shape (K, >=3) with north_m, east_m, radius_m (further columns,
    e.g. velocities, are ignored: the route is for static obstacles).
    hard_clearance_m: a goal closer than this to an obstacle's edge is
    unreachable (the caller passes the body radius).
    """
    start = (float(start_xy[0]), float(start_xy[1]))
    goal = (float(goal_xy[0]), float(goal_xy[1]))
    if not all(math.isfinite(v) for v in (*start, *goal, clearance_m, hard_clearance_m)):
        return Route(False, (), math.inf, f"non-finite start {start}, goal {goal} or clearance")
    obs = np.asarray(obstacles, dtype=float)
    obs = obs.reshape(0, 3) if obs.size == 0 else obs[:, :3]
    centres = obs[:, :2].copy()
    radii = obs[:, 2] + clearance_m

    # Goal inside an obstacle: unreachable; start or goal in a margin: shrink that circle.
    for label, pt in (("goal", goal), ("start", start)):
        if len(obs) == 0:
            break
        dist = np.hypot(centres[:, 0] - pt[0], centres[:, 1] - pt[1])
        hard = obs[:, 2] + hard_clearance_m
        inside = np.flatnonzero(dist < hard)
        if label == "goal" and len(inside):
            k = int(inside[0])
            return Route(False, (), math.inf,
                         f"goal {goal} is inside obstacle {k} at ({obs[k, 0]:.1f}, {obs[k, 1]:.1f}) "
                         f"r={obs[k, 2]:.1f} m: "
                         f"{dist[k]:.2f} m from its centre, needs {hard[k]:.2f} m")
        if label == "start" and len(inside):
            logger.warning("route: start %s is within %.2f m of obstacle %d's edge", start,
                           hard_clearance_m, int(inside[0]))
        radii = np.where(dist < radii, dist * _SHRINK, radii)

    # Nodes: start, goal, then the polygon vertices outside every inflated circle.
    n_sides = int(polygon_sides)
    ang = 2.0 * math.pi * (np.arange(n_sides) + 0.5) / n_sides
    scale = 1.0 / math.cos(math.pi / n_sides) + 1e-9
    verts = []
    for (cx, cy), rr in zip(centres, radii, strict=True):
        verts.append(np.column_stack([cx + rr * scale * np.cos(ang), cy + rr * scale * np.sin(ang)]))
    vert_arr = np.vstack(verts) if verts else np.zeros((0, 2))
    if len(vert_arr):
        ddx = vert_arr[:, 0:1] - centres[None, :, 0]
        ddy = vert_arr[:, 1:2] - centres[None, :, 1]
        outside = np.all(ddx * ddx + ddy * ddy >= ((radii - _TANGENT_TOL_M) ** 2)[None, :], axis=1)
        vert_arr = vert_arr[outside]
    nodes = np.vstack([np.array([start, goal]), vert_arr])
    n_nodes = len(nodes)

    # A* with lazy visibility, heuristic = straight distance to the goal.
    g_cost = np.full(n_nodes, math.inf)
    parent = np.full(n_nodes, -1)
    closed = np.zeros(n_nodes, dtype=bool)
    g_cost[0] = 0.0
    h = np.hypot(nodes[:, 0] - goal[0], nodes[:, 1] - goal[1])
    heap: list[tuple[float, int]] = [(float(h[0]), 0)]
    while heap:
        _, u = heapq.heappop(heap)
        if closed[u]:
            continue
        if u == 1:
            break
        closed[u] = True
        open_idx = np.flatnonzero(~closed)
        vis = segments_clear(nodes[u], nodes[open_idx], centres, radii)
        cand = open_idx[vis]
        step = np.hypot(nodes[cand, 0] - nodes[u, 0], nodes[cand, 1] - nodes[u, 1])
        new_g = g_cost[u] + step
        better = new_g < g_cost[cand]
        for v_node, gv in zip(cand[better], new_g[better], strict=True):
            g_cost[v_node] = gv
            parent[v_node] = u
            heapq.heappush(heap, (float(gv + h[v_node]), int(v_node)))
    if not math.isfinite(g_cost[1]):
        return Route(False, (), math.inf,
                     f"no route from {start} to {goal} keeps {clearance_m:.2f} m from the obstacles: "
                     f"the goal or the start is enclosed")
    chain = []
    node = 1
    while node != 0:
        chain.append((float(nodes[node, 0]), float(nodes[node, 1])))
        node = int(parent[node])
    chain.reverse()
    return Route(True, tuple(chain), _path_length(start, chain), "")
