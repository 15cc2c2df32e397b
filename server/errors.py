"""Error answers of the REST API that stay small and always encode, whatever the input was.

FastAPI's own 422 echoes the whole input of every error (a 100 MB body got a 104 MB answer), walks it
recursively (JSON nested 484 deep raised RecursionError: a 500), and encodes with UTF-8, which a lone
surrogate (``"\\ud800"``, legal in JSON text) cannot be (another 500). Here:

* a 422 lists at most :data:`MAX_ERRORS` errors (then one that says how many more there were), each with
  its ``loc``, ``msg``, ``type`` and its ``input``: a number, boolean or null as itself, a string cut to
  :data:`MAX_EXCERPT` characters, an object or array as a JSON text of at most :data:`MAX_EXCERPT`
  characters, built without walking beyond :data:`MAX_EXCERPT_DEPTH` levels;
* every string of an error answer (422 or an ``HTTPException``'s detail) is cut to a bounded length
  and has its lone surrogates written as ``\\udXXX`` escapes, so it always encodes.
"""

from __future__ import annotations

import json
import math
from typing import Any

from fastapi import Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from starlette.exceptions import HTTPException as StarletteHTTPException

MAX_ERRORS = 20  # errors listed in one 422
MAX_EXCERPT = 200  # characters of the input quoted per error
MAX_EXCERPT_DEPTH = 4  # levels of a nested input shown before "..."
MAX_TEXT = 500  # characters of a message or a detail string
MAX_LOC = 10  # parts of an error's location
MAX_LOC_PART = 100  # characters of one part
ELLIPSIS = "..."


def clean_text(text: str, limit: int = MAX_TEXT) -> str:
    """``text`` cut to ``limit`` characters, lone surrogates written as backslash escapes."""
    if len(text) > limit:
        text = text[: limit - len(ELLIPSIS)] + ELLIPSIS
    return text.encode("utf-8", "backslashreplace").decode("utf-8")


def excerpt(value: Any, limit: int = MAX_EXCERPT) -> str:
    """A JSON rendering of ``value`` of at most ``limit`` characters (``...`` marks a cut), whose
    strings are ASCII (``\\udXXX`` for a lone surrogate); work is bounded by ``limit``, not by the
    value's size."""
    out: list[str] = []
    size = 0

    def put(text: str) -> bool:
        nonlocal size
        out.append(text)
        size += len(text)
        return size <= limit

    def walk(item: Any, depth: int) -> bool:
        if isinstance(item, dict | list | tuple):
            if depth >= MAX_EXCERPT_DEPTH:
                return put(ELLIPSIS)
            is_dict = isinstance(item, dict)
            if not put("{" if is_dict else "["):
                return False
            entries: Any = item.items() if isinstance(item, dict) else ((None, child) for child in item)
            for index, (key, child) in enumerate(entries):
                if index and not put(", "):
                    return False
                if is_dict and not put(json.dumps(str(key)[:limit]) + ": "):
                    return False
                if not walk(child, depth + 1):
                    return False
            return put("}" if is_dict else "]")
        if isinstance(item, str):
            return put(json.dumps(item[:limit]))
        if isinstance(item, float) and not math.isfinite(item):
            return put(str(item))
        if item is None or isinstance(item, bool | int | float):
            return put(json.dumps(item) if not isinstance(item, int) or abs(item) < 10**30 else "<int>")
        return put(json.dumps(str(item)[:limit]))

    walk(value, 0)
    text = "".join(out)
    if len(text) > limit:
        text = text[: limit - len(ELLIPSIS)] + ELLIPSIS
    return text


def input_excerpt(value: Any) -> Any:
    """What a 422 quotes of an input: a number, boolean or null as itself, a string cut to
    :data:`MAX_EXCERPT` characters, anything else (objects, arrays, infinities) as an :func:`excerpt`."""
    if value is None or isinstance(value, bool):
        return value
    if isinstance(value, int) and abs(value) < 10**15:
        return value
    if isinstance(value, float) and math.isfinite(value):
        return value
    if isinstance(value, str):
        return clean_text(value, MAX_EXCERPT)
    return excerpt(value)


def bounded_errors(errors: list[Any]) -> list[dict[str, Any]]:
    """FastAPI's validation errors, bounded in count and size (see the module docstring)."""
    shown: list[dict[str, Any]] = []
    for error in errors[:MAX_ERRORS]:
        loc = [
            part if isinstance(part, int) else clean_text(str(part), MAX_LOC_PART)
            for part in list(error.get("loc", ()))[:MAX_LOC]
        ]
        item: dict[str, Any] = {
            "loc": loc,
            "msg": clean_text(str(error.get("msg", ""))),
            "type": clean_text(str(error.get("type", "")), MAX_LOC_PART),
        }
        if "input" in error:
            item["input"] = input_excerpt(error["input"])
        shown.append(item)
    if len(errors) > MAX_ERRORS:
        shown.append(
            {"loc": ["body"], "msg": f"and {len(errors) - MAX_ERRORS} more errors", "type": "too_many_errors"}
        )
    return shown


def clean_detail(detail: Any) -> Any:
    """An ``HTTPException`` detail (a string, or our 422 list of dicts) bounded and encodable."""
    if isinstance(detail, str):
        return clean_text(detail)
    if isinstance(detail, list) and all(isinstance(item, dict) for item in detail):
        return bounded_errors(detail)
    return excerpt(detail, MAX_TEXT)


async def validation_error(request: Request, error: Exception) -> JSONResponse:
    """The 422 answer to a request the schemas refuse: bounded, and always encodable."""
    assert isinstance(error, RequestValidationError)
    return JSONResponse({"detail": bounded_errors(list(error.errors()))}, status_code=422)


async def http_error(request: Request, error: Exception) -> JSONResponse:
    """An ``HTTPException`` as ``{"detail": ...}``, its detail bounded and encodable."""
    assert isinstance(error, StarletteHTTPException)
    return JSONResponse(
        {"detail": clean_detail(error.detail)}, status_code=error.status_code, headers=error.headers
    )
