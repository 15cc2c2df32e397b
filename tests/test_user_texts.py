"""What a user reads (the README, the OpenAPI texts, the command line's help) points only at what a
user has: no sections of the project's design notes, which are not shipped."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from server.app import create_app
from spinoza.cli import build_parser

ROOT = Path(__file__).resolve().parents[1]
# "DESIGN 5", "DESIGN section 4", "a section-4 obstacle", "DESIGN.md"
DESIGN_REFERENCE = re.compile(r"DESIGN|\bsection[- ]\d", re.IGNORECASE)


def test_the_readme_points_at_no_design_section() -> None:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    assert DESIGN_REFERENCE.findall(text) == []


def test_the_openapi_texts_point_at_no_design_section() -> None:
    schema = json.dumps(create_app(start_runner=False).openapi())
    assert DESIGN_REFERENCE.findall(schema) == []


@pytest.mark.parametrize("command", [None, "calibrate", "render", "stereo", "run", "plan", "serve", "bench"])
def test_the_command_line_help_points_at_no_design_section(command: str | None) -> None:
    parser = build_parser()
    if command is not None:
        subparsers = next(a for a in parser._actions if a.dest == "command")
        parser = subparsers.choices[command]  # type: ignore[attr-defined]
    assert DESIGN_REFERENCE.findall(parser.format_help()) == []
