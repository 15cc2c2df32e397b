"""The true world, for people to look at: ``GET /api/world`` and ``GET /api/world/movers``.

What is shown is the simulation's own world (the :class:`~spinoza.sim.world.WorldSnapshot` the runner
publishes after every step): its walls, its static obstacles and its walkers where they are now. It
is the truth and is marked so in every answer (``"truth": true`` and :data:`TRUTH_DESCRIPTION`). The
robot's mind never gets it: the runner hands the robot observations only, and these endpoints read
the published world, not the robot.

Every solid is seen from above: a polygon ``outline`` (m, counter-clockwise) or a circle (``center``,
``radius``), filling the heights ``base`` to ``height`` (m; ``base`` is 0 but for a table's top, which
stands on its four legs: a table is five solids of one obstacle id). A wall polyline is one
rectangle per segment, with square caps, exactly as the physics and the renderer have it. The walls
and obstacles change only when the world is edited or reset; ``static_key`` names their version,
and their JSON is built once per version.
"""

from __future__ import annotations

import threading
from typing import Any

from spinoza.sim.world import Solid, WorldSnapshot

TRUTH_DESCRIPTION = (
    "The simulation's true world (walls, static obstacles, walkers at this instant), for display "
    "only: the robot never receives it and maps from its own cameras alone."
)
COORDINATE_DIGITS = 4  # m: 0.1 mm
STATIC_CACHE_SIZE = 4  # versions of the walls and obstacles kept encoded

_cache: dict[str, tuple[list[dict[str, Any]], list[dict[str, Any]]]] = {}
_cache_lock = threading.Lock()


def _round(value: float) -> float:
    return round(float(value), COORDINATE_DIGITS)


def solid_json(solid: Solid) -> dict[str, Any]:
    """One solid as plain JSON: ``kind``, ``key`` (wall index, obstacle id or mover index), ``base``
    and ``height`` (m) and either ``outline`` or ``center`` and ``radius`` (the others None)."""
    out: dict[str, Any] = {
        "kind": solid.kind,
        "key": int(solid.key),
        "base": _round(solid.base),
        "height": _round(solid.height),
    }
    if solid.outline is not None:
        out.update(outline=[[_round(x), _round(y)] for x, y in solid.outline], center=None, radius=None)
    else:
        out.update(outline=None, center=[_round(c) for c in solid.center], radius=_round(solid.radius))
    return out


def static_key(world: WorldSnapshot) -> str:
    """A name of this version of the walls and obstacles: it changes with every edit and reset."""
    return f"{world.world_token}.{world.static_version}"


def _static(world: WorldSnapshot) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """The walls and the obstacles as JSON, built once per :func:`static_key`."""
    key = static_key(world)
    with _cache_lock:
        cached = _cache.get(key)
    if cached is not None:
        return cached
    walls = [solid_json(s) for s in world.static_solids if s.kind == "wall"]
    obstacles = [solid_json(s) for s in world.static_solids if s.kind != "wall"]
    with _cache_lock:
        while len(_cache) >= STATIC_CACHE_SIZE:
            _cache.pop(next(iter(_cache)))
        _cache[key] = (walls, obstacles)
    return walls, obstacles


def _header(scenario: str, world: WorldSnapshot) -> dict[str, Any]:
    return {
        "truth": True,
        "description": TRUTH_DESCRIPTION,
        "scenario": scenario,
        "time": round(world.time, 4),
        "static_key": static_key(world),
    }


def movers_json(scenario: str, world: WorldSnapshot) -> dict[str, Any]:
    """The walkers where they are at ``world.time`` (the frequent poll of the dashboard)."""
    return {**_header(scenario, world), "movers": [solid_json(s) for s in world.movers]}


def world_json(scenario: str, world: WorldSnapshot) -> dict[str, Any]:
    """The whole true world: its size (m), walls, obstacles and walkers."""
    walls, obstacles = _static(world)
    return {
        **_header(scenario, world),
        "size": [_round(world.size[0]), _round(world.size[1])],
        "walls": walls,
        "obstacles": obstacles,
        "movers": [solid_json(s) for s in world.movers],
    }
