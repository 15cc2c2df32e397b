"""The Gymnasium environments (spinoza.env): Gymnasium's own checker, determinism, truth only in info."""

from __future__ import annotations

import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import spinoza.env  # noqa: F401  (registers the environments)
from spinoza.env import NO_RETURN, ExploreEnv, GotoEnv


@pytest.mark.parametrize("env_id", ["spinoza/Explore-v0", "spinoza/Goto-v0"])
def test_check_env_passes_without_warnings(env_id: str) -> None:
    env = gymnasium.make(env_id)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # any warning of the checker fails the test
        check_env(env.unwrapped, skip_render_check=True)
    env.close()


@pytest.mark.parametrize("sensor", ["binocular", "laser", "sonar", "ideal"])
def test_check_env_passes_for_every_sensor(sensor: str) -> None:
    env = gymnasium.make("spinoza/Explore-v0", sensor=sensor)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped, skip_render_check=True)
    env.close()


def test_a_range_sensor_observes_a_scan_along_its_fixed_beams_instead_of_images() -> None:
    env = ExploreEnv(sensor="laser")
    obs, _ = env.reset(seed=1)
    assert set(obs) == {"scan", "new_frame", "odometry", "time"}
    layout = env.scan_layout
    assert layout is not None and obs["scan"].shape == (361,) and layout.max_range == 8.0
    seen = obs["scan"] != NO_RETURN
    assert seen.any() and (obs["scan"][seen] > 0).all() and (obs["scan"][seen] <= 8.0).all()
    # each range is from the beam's origin along its axis: the true distance there, within the noise
    world, pose = env.sim.world, env.sim.T_world_robot
    assert world is not None
    start = pose.apply(layout.origin[0])
    truth = world.ray_distances((float(start[0]), float(start[1])), pose.theta + layout.bearing, 8.0)
    assert np.array_equal(np.isfinite(truth), seen)
    assert np.abs(obs["scan"][seen] - truth[seen]).max() < 0.06
    sonar = ExploreEnv(sensor="sonar")
    obs, _ = sonar.reset(seed=1)
    assert obs["scan"].shape == (16,) and sonar.scan_layout is not None
    binocular = ExploreEnv(sensor="binocular")
    obs, _ = binocular.reset(seed=1)
    assert set(obs["images"]) == {"ref", "left"}
    with pytest.raises(ValueError, match="sensor must be one of"):
        ExploreEnv(sensor="radar")


def episode(seed: int, steps: int) -> tuple[list[np.ndarray], list[float], list[tuple[float, float, float]]]:
    env = ExploreEnv()
    env.action_space.seed(seed)
    obs, _ = env.reset(seed=seed)
    refs, rewards, poses = [obs["images"]["ref"]], [], []
    for _ in range(steps):
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        refs.append(obs["images"]["ref"])
        rewards.append(float(reward))
        poses.append(info["T_world_robot"])
        if terminated or truncated:
            break
    return refs, rewards, poses


def test_a_random_policy_runs_200_steps_and_one_seed_gives_the_same_episode_bit_for_bit() -> None:
    a, b = episode(7, 200), episode(7, 200)
    assert len(a[1]) == len(b[1]) == 200
    assert all(np.array_equal(x, y) for x, y in zip(a[0], b[0], strict=True))
    assert a[1] == b[1] and a[2] == b[2]
    c = episode(8, 200)
    assert c[2] != a[2]  # another seed, another episode
    assert sum(a[1]) > 0  # the reference sensor covered new floor


def test_the_observation_holds_no_truth_and_info_holds_it() -> None:
    env = ExploreEnv()
    obs, info = env.reset(seed=1)
    assert set(obs) == {"images", "new_frame", "odometry", "time"}
    assert "T_world_robot" in info and "collisions" in info and "coverage" in info
    obs, *_ = env.step(np.array([0.6, 0.0], dtype=np.float32))
    # the odometry is the increment since the last step, not the pose
    assert obs["odometry"][0] == pytest.approx(env.sim.distance_travelled, abs=1e-6)
    assert obs["odometry"][0] < 0.1


def test_the_goal_variant_takes_its_goal_from_the_options_and_ends_there() -> None:
    env = GotoEnv()
    _, info = env.reset(seed=0, options={"goal": (1.5, 1.0)})
    assert info["goal"] == (1.5, 1.0)
    x, y, theta = info["T_world_robot"]
    # drive straight at the goal: the reward is the distance gained, and the episode ends at the goal
    total, terminated = 0.0, False
    for _ in range(400):
        x, y, theta = info["T_world_robot"]
        heading = np.arctan2(1.0 - y, 1.5 - x)
        error = (heading - theta + np.pi) % (2 * np.pi) - np.pi
        v, w = 0.3 if abs(error) < 0.3 else 0.0, np.clip(2 * error, -1.5, 1.5)
        action = np.array([v, w] / env.limits, dtype=np.float32)
        _, reward, terminated, _, info = env.step(action)
        total += float(reward)
        if terminated:
            break
    assert terminated and info["distance_to_goal"] <= 0.10
    with pytest.raises(ValueError, match="outside the world"):
        env.reset(seed=0, options={"goal": (99.0, 1.0)})
