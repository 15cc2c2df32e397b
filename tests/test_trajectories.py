"""Trajectories in TUM files and their errors by evo (spinoza.trajectories, issue 13)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from spinoza import metrics
from spinoza.sim.scenario import REALISTIC_ODOMETRY, load_scenario
from spinoza.simulation import Simulation
from spinoza.trajectories import RPE_DELTA, Trajectory, errors


def line(n: int = 41, offset: tuple[float, float] = (0.0, 0.0), bend: float = 0.0) -> Trajectory:
    """2 m along x in n poses; ``offset`` shifts every position, ``bend`` (rad per m) turns the heading
    and the way."""
    s = np.linspace(0.0, 2.0, n)
    theta = bend * s
    if bend:
        x, y = np.sin(theta) / bend, (1 - np.cos(theta)) / bend
    else:
        x, y = s, np.zeros(n)
    return Trajectory(np.arange(n) * 0.1, np.column_stack([x + offset[0], y + offset[1], theta]))


def test_a_tum_file_is_read_back_by_evo_as_written(tmp_path: Path) -> None:
    from evo.tools.file_interface import read_tum_trajectory_file

    trajectory = Trajectory(np.array([0.0, 0.5]), np.array([[1.0, 2.0, math.pi / 2], [1.5, 2.0, -0.3]]))
    trajectory.write_tum(tmp_path / "t.tum")
    read = read_tum_trajectory_file(tmp_path / "t.tum")
    np.testing.assert_allclose(read.timestamps, [0.0, 0.5])
    np.testing.assert_allclose(read.positions_xyz, [[1.0, 2.0, 0.0], [1.5, 2.0, 0.0]])
    # a yaw quaternion (w, x, y, z) = (cos(theta/2), 0, 0, sin(theta/2))
    np.testing.assert_allclose(
        read.orientations_quat_wxyz[0], [math.cos(math.pi / 4), 0, 0, math.sin(math.pi / 4)]
    )


def test_an_offset_trajectory_has_its_offset_as_ate_and_no_relative_error() -> None:
    result = errors(line(), line(offset=(0.3, 0.4)))
    assert result["ate_rms_m"] == pytest.approx(0.5) and result["ate_max_m"] == pytest.approx(0.5)
    assert result["rpe_rms_m"] == pytest.approx(0.0, abs=1e-9)


def test_a_bending_estimate_drifts_per_metre_and_a_short_run_has_no_rpe() -> None:
    bent = errors(line(), line(bend=0.1))
    assert bent["rpe_rms_m"] is not None and bent["rpe_rms_m"] > 0.0
    assert bent["ate_max_m"] > bent["ate_rms_m"] > 0.0  # the error grows along the way
    short = Trajectory(np.array([0.0, 0.1]), np.array([[0.0, 0.0, 0.0], [RPE_DELTA / 2, 0.0, 0.0]]))
    assert errors(short, short)["rpe_rms_m"] is None
    with pytest.raises(ValueError, match="same stamps"):
        errors(line(), line(n=40))


def test_the_monitor_records_every_step_and_evo_sees_the_drift_of_a_drifting_odometry() -> None:
    scenario = load_scenario("lab")
    drifting = scenario.model_copy(
        update={"robot": scenario.robot.model_copy(update={"odometry": REALISTIC_ODOMETRY})}
    )
    results = []
    for world in (scenario, drifting):
        sim = Simulation.with_agent()
        sim.reset(world, seed=2)
        assert sim.agent is not None and sim.world is not None
        sim.agent.start_exploring()
        monitor = metrics.Monitor()
        monitor.observe(sim)
        for _ in range(300):  # 15 s
            sim.step()
            monitor.observe(sim)
        monitor.observe(sim)  # twice without a step: one pose
        # a pose at reset (the agent's first frame) and at every frame since, one per 10 periods
        assert len(monitor.poses) == sim.agent.frames == 31
        assert [p[0] for p in monitor.poses[:3]] == pytest.approx([0.0, 0.5, 1.0])
        results.append(monitor.trajectory_errors())
    ideal, drift = results
    assert ideal is not None and drift is not None
    assert ideal["odometry"] == {"ate_rms_m": 0.0, "ate_max_m": 0.0, "rpe_rms_m": 0.0}
    assert drift["odometry"]["ate_rms_m"] > 0.0 and drift["odometry"]["rpe_rms_m"] > 0.0
