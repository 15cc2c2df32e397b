"""Pydantic validation errors as one line per problem, shared by every file format we read
(scenarios, rig files): ``source: field.path: reason``."""

from __future__ import annotations

from pydantic import ValidationError

# pydantic puts a tagged union's tag in the path; these are the scenario format's obstacle tags
_UNION_TAGS = frozenset({"box", "circle", "polygon"})


def _field_path(loc: tuple[int | str, ...]) -> str:
    """``("obstacles", 0, "circle", "center", 1)`` -> ``obstacles[0].center[1]``."""
    path = ""
    for i, part in enumerate(loc):
        if isinstance(part, int):
            path += f"[{part}]"
        elif not (part in _UNION_TAGS and i > 0 and (isinstance(loc[i - 1], int) or loc[i - 1] == "shape")):
            path += f".{part}" if path else part
    return path


def format_validation_error(source: str, error: ValidationError) -> str:
    """One line per problem: ``source: field.path: reason``, paths as ``walls[0].points``.

    A wrong scalar value is quoted after the reason (``(got 'marble')``).
    """
    lines = []
    for item in error.errors()[:5]:
        loc = _field_path(item["loc"])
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
