"""Pydantic validation errors as one line per problem, shared by every file format we read
(scenarios, rig files): ``source: field.path: reason``; and the range checks of the stages' frozen
configs (:func:`require_positive`, :func:`require_non_negative`, :func:`require_count`)."""

from __future__ import annotations

import math
from collections.abc import Mapping

from pydantic import ValidationError


def require_positive(values: Mapping[str, float], unit: str = "number") -> None:
    """ValueError naming the first of ``values`` (name -> value) that is not a positive finite
    number (``unit``, e.g. "number of seconds", words the message)."""
    for name, value in values.items():
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"{name} must be a positive finite {unit}, not {value!r}")


def require_non_negative(values: Mapping[str, float]) -> None:
    """ValueError naming the first of ``values`` that is not a finite number >= 0."""
    for name, value in values.items():
        if not (math.isfinite(value) and value >= 0):
            raise ValueError(f"{name} must be a finite number >= 0, not {value!r}")


def require_count(values: Mapping[str, int]) -> None:
    """ValueError naming the first of ``values`` that is not an integer >= 1."""
    for name, count in values.items():
        if not (isinstance(count, int) and count >= 1):
            raise ValueError(f"{name} must be an integer >= 1, not {count!r}")


# pydantic puts a tagged union's tag in the path; these are the scenario format's tags: an obstacle's
# type (in obstacles[i], movers[i].shape, events[i].obstacle) and an event's action (events[i])
_UNION_TAGS = frozenset({"box", "circle", "polygon", "table"})
_EVENT_TAGS = frozenset({"move", "remove", "add"})


def _is_tag(loc: tuple[int | str, ...], i: int) -> bool:
    part = loc[i]
    if i == 0 or not isinstance(part, str):
        return False
    before = loc[i - 1]
    if part in _UNION_TAGS:
        return isinstance(before, int) or before in ("shape", "obstacle")
    return part in _EVENT_TAGS and isinstance(before, int) and i >= 2 and loc[i - 2] == "events"


def _field_path(loc: tuple[int | str, ...]) -> str:
    """``("obstacles", 0, "circle", "center", 1)`` -> ``obstacles[0].center[1]``."""
    path = ""
    for i, part in enumerate(loc):
        if isinstance(part, int):
            path += f"[{part}]"
        elif not _is_tag(loc, i):
            path += f".{part}" if path else part
    return path


def format_validation_error(source: str, error: ValidationError) -> str:
    """One line per problem: ``source: field.path: reason``, paths as ``walls[0].points``.

    A wrong scalar value is quoted after the reason (``(got 'marble')``).
    """
    lines = []
    for item in error.errors()[:5]:
        where = tuple(item["loc"])
        if item["type"] in ("union_tag_invalid", "union_tag_not_found"):
            # name the tag's own field (events[0].action), not only the object that lacks a good one
            where += (str(item.get("ctx", {}).get("discriminator", "")).strip("'"),)
        loc = _field_path(where)
        msg = item["msg"].removeprefix("Value error, ")
        value = item.get("input")
        shown = item["type"] not in ("missing", "extra_forbidden")  # the value of a typo'd key is noise
        if shown and isinstance(value, str | int | float) and len(repr(value)) <= 40:
            msg += f" (got {value!r})"
        lines.append(f"{source}: {loc}: {msg}" if loc else f"{source}: {msg}")
    more = len(error.errors()) - 5
    if more > 0:
        lines.append(f"{source}: ... and {more} more problems")
    return "\n".join(lines)
