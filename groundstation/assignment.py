"""Which vessel takes which slot: a minimum-cost assignment (default setting).

With the paper's fixed assignment (vessel i to slot i) random starts often
need vessels to cross each other's way, and the potential's local minima
then hold two hulls side by side for good.  Assigning vessels to slots so
that the sum of squared distances is smallest makes the straight paths to
the slots cross-free (Turpin, Michael and Kumar, "CAPT: concurrent
assignment and planning of trajectories for multiple robots", IJRR 2014),
which is what removes those jams.  The ground station assigns at mission
start and at each shape change, from the vessels' reported hull positions,
and announces the assignment with the shape.
"""
from __future__ import annotations

import math
from collections.abc import Sequence


def hungarian(cost: Sequence[Sequence[float]]) -> list[int]:
    """Minimum-cost perfect matching of a square cost matrix: row r -> column result[r].

    O(n^3) shortest augmenting paths with potentials (Kuhn-Munkres); deterministic,
    ties resolved toward lower indices.
    """
    n = len(cost)
    if any(len(row) != n for row in cost):
        raise ValueError("hungarian: the cost matrix must be square")
    inf = math.inf
    u = [0.0] * (n + 1)
    v = [0.0] * (n + 1)
    match_col = [0] * (n + 1)   # match_col[j] = row (1-based) assigned to column j
    way = [0] * (n + 1)
    for i in range(1, n + 1):
        match_col[0] = i
        j0 = 0
        minv = [inf] * (n + 1)
        used = [False] * (n + 1)
        while True:
            used[j0] = True
            i0 = match_col[j0]
            delta = inf
            j1 = 0
            for j in range(1, n + 1):
                if not used[j]:
                    cur = cost[i0 - 1][j - 1] - u[i0] - v[j]
                    if cur < minv[j]:
                        minv[j] = cur
                        way[j] = j0
                    if minv[j] < delta:
                        delta = minv[j]
                        j1 = j
            for j in range(n + 1):
                if used[j]:
                    u[match_col[j]] += delta
                    v[j] -= delta
                else:
                    minv[j] -= delta
            j0 = j1
            if match_col[j0] == 0:
                break
        while j0:
            j1 = way[j0]
            match_col[j0] = match_col[j1]
            j0 = j1
    result = [0] * n
    for j in range(1, n + 1):
        result[match_col[j] - 1] = j - 1
    return result


def assign_slots(vessel_xy: Sequence[tuple[float, float]], slot_xy: Sequence[tuple[float, float]]) -> tuple[int, ...]:
    """Slot index per vessel minimising the sum of squared distances (fleet frame, m)."""
    if len(vessel_xy) != len(slot_xy):
        raise ValueError(f"{len(vessel_xy)} vessels for {len(slot_xy)} slots")
    for x, y in vessel_xy:
        if not (math.isfinite(x) and math.isfinite(y)):
            raise ValueError("a vessel position is not finite")
    cost = [[(vx - sx) ** 2 + (vy - sy) ** 2 for sx, sy in slot_xy] for vx, vy in vessel_xy]
    return tuple(hungarian(cost))
