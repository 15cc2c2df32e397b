"""Progress on stderr: ``spinoza run``'s bar ends at 100 % when the task is done; ``spinoza bench``
names the benchmark under way."""

from __future__ import annotations

import re
from typing import Any

import pytest

from spinoza import bench
from spinoza.cli import main


def bar_frames(stderr: str) -> list[str]:
    return [frame.strip() for frame in re.split(r"[\r\n]", stderr) if frame.strip()]


def test_a_run_that_reaches_its_goal_ends_its_bar_at_100_percent(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", "--scenario", "lab", "--goal", "2.2,2.0"]) == 0
    frames = bar_frames(capsys.readouterr().err)
    assert frames, "no progress bar"
    assert frames[-1].startswith("100%"), frames[-1]
    assert "status=reached" in frames[-1]


def test_bench_shows_which_benchmark_runs(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    def fake(frames: int = 30) -> dict[str, Any]:
        return {"ms": 1.0}

    monkeypatch.setattr(bench, "TARGETS", {"first": fake, "second": fake})
    assert main(["bench", "--json"]) == 0
    captured = capsys.readouterr()
    frames = bar_frames(captured.err)
    assert any("bench first" in f and "0/2" in f for f in frames), frames
    assert any("bench second" in f and "1/2" in f for f in frames), frames
    assert '"first"' in captured.out and '"second"' in captured.out
