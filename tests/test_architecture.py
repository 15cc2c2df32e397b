"""The two halves of DESIGN 1, by construction: the import contracts (import-linter) hold, a forbidden
import is caught, and the agent's observation holds no truth."""

from __future__ import annotations

import dataclasses
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np

from spinoza.agent import Observation
from spinoza.sim.scenario import load_scenario
from spinoza.simulation import Simulation

ROOT = Path(__file__).resolve().parents[1]
LINT_IMPORTS = Path(sys.executable).parent / "lint-imports"


def lint_imports(tree: Path) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": str(tree)}  # the tree's packages before the installed ones
    return subprocess.run(
        [str(LINT_IMPORTS), "--no-cache"], cwd=tree, env=env, capture_output=True, text=True, timeout=120
    )


def copy_tree(tmp_path: Path) -> Path:
    tree = tmp_path / "tree"
    for name in ("spinoza", "server"):
        shutil.copytree(ROOT / name, tree / name, ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(ROOT / "pyproject.toml", tree / "pyproject.toml")
    return tree


def test_the_contracts_hold_on_the_tree(tmp_path: Path) -> None:
    result = lint_imports(copy_tree(tmp_path))
    assert result.returncode == 0, result.stdout[-2000:]
    assert "BROKEN" not in result.stdout


def test_a_forbidden_import_in_the_agent_is_caught(tmp_path: Path) -> None:
    tree = copy_tree(tmp_path)
    control = tree / "spinoza" / "navigation" / "control.py"
    control.write_text(control.read_text() + "\nfrom spinoza.sim import world  # the truth, smuggled in\n")
    result = lint_imports(tree)
    assert result.returncode != 0
    assert "BROKEN" in result.stdout
    assert "spinoza.navigation.control -> spinoza.sim.world" in result.stdout


def test_a_forbidden_import_of_pymunk_is_caught_even_through_another_module(tmp_path: Path) -> None:
    tree = copy_tree(tmp_path)
    frames = tree / "spinoza" / "perception" / "frames.py"
    frames.write_text(frames.read_text() + "\nimport pymunk  # physics in the robot's mind\n")
    result = lint_imports(tree)
    assert result.returncode != 0
    assert "spinoza.perception.frames -> pymunk" in result.stdout


def test_the_observation_holds_no_truth() -> None:
    names = {f.name for f in dataclasses.fields(Observation)}
    # the bump ring is the robot's own touch sense: bearings of contacts, nothing of what touches it
    assert names == {"time", "odometry", "images", "scan", "bumps"}
    sim = Simulation.with_agent()
    observation = sim.reset(load_scenario("lab"))
    assert observation.images is not None and set(observation.images) == {"ref", "left", "top"}
    for image in observation.images.values():
        assert isinstance(image, np.ndarray) and image.dtype == np.uint8  # pixels, no depth
    # the odometry is an increment (zero at the start), not the true pose
    assert (observation.odometry.x, observation.odometry.y, observation.odometry.theta) == (0.0, 0.0, 0.0)
    step = sim.step()
    assert step.images is None and step.scan is None  # between frames: only the odometry
