"""The robot's trajectories and their errors (issue 13): the true pose and the odometry pose, written
in the TUM format and compared by `evo <https://github.com/MichaelGrupp/evo>`_, the community's tool,
not by code of ours.

* ATE, the absolute trajectory error: the distance (m) between the estimated and the true position
  at each instant, its RMS and maximum. Unaligned: the odometry frame starts at the true start pose,
  and the map is built in it, so an offset is an error of the map too.
* RPE, the relative pose error: the error (m) of the estimated motion over each :data:`RPE_DELTA`
  metres the robot truly drove (evo's ``delta_unit`` metres, pairs from the reference), RMS: the
  drift per metre, whatever came before.

Truth: metrics and tests only; the agent never sees any of this.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

RPE_DELTA = 1.0  # m driven over which the RPE compares the motions


@dataclass(frozen=True)
class Trajectory:
    """``stamps`` float64[N] (s, increasing) and ``poses`` float64[N, 3] (x m, y m, theta rad), all
    in one frame."""

    stamps: np.ndarray
    poses: np.ndarray

    def __post_init__(self) -> None:
        if self.poses.ndim != 2 or self.poses.shape[1] != 3 or self.stamps.shape != (len(self.poses),):
            raise ValueError(
                f"poses must be [N, 3] with N stamps, got {self.poses.shape} and {self.stamps.shape}"
            )

    def tum(self) -> str:
        """The TUM text: one ``t x y z qx qy qz qw`` line per pose (z = 0, a yaw quaternion)."""
        half = self.poses[:, 2] / 2.0
        return "".join(
            f"{t:.4f} {x:.6f} {y:.6f} 0 0 0 {math.sin(h):.9f} {math.cos(h):.9f}\n"
            for t, (x, y, _), h in zip(self.stamps, self.poses, half, strict=True)
        )

    def write_tum(self, path: Path) -> None:
        path.write_text("# timestamp tx ty tz qx qy qz qw\n" + self.tum(), encoding="utf-8")

    def path_length(self) -> float:
        """m along the positions."""
        return float(np.sum(np.hypot(*np.diff(self.poses[:, :2], axis=0).T))) if len(self.poses) > 1 else 0.0


def _evo(trajectory: Trajectory) -> Any:
    from evo.core.trajectory import PoseTrajectory3D

    half = trajectory.poses[:, 2] / 2.0
    xyz = np.column_stack([trajectory.poses[:, :2], np.zeros(len(half))])
    wxyz = np.column_stack([np.cos(half), np.zeros(len(half)), np.zeros(len(half)), np.sin(half)])
    return PoseTrajectory3D(positions_xyz=xyz, orientations_quat_wxyz=wxyz, timestamps=trajectory.stamps)


def errors(reference: Trajectory, estimate: Trajectory) -> dict[str, float | None]:
    """evo's ATE (``ate_rms_m``, ``ate_max_m``) and RPE over :data:`RPE_DELTA` m (``rpe_rms_m``; None
    when the reference drove less than that) of ``estimate`` against ``reference`` (the same stamps).
    ValueError when the stamps differ or there are fewer than 2 poses."""
    from evo.core import metrics

    if len(reference.stamps) < 2 or not np.array_equal(reference.stamps, estimate.stamps):
        raise ValueError("the trajectories need the same stamps, 2 at least")
    pair = (_evo(reference), _evo(estimate))
    ape = metrics.APE(metrics.PoseRelation.translation_part)
    ape.process_data(pair)
    out: dict[str, float | None] = {
        "ate_rms_m": round(float(ape.get_statistic(metrics.StatisticsType.rmse)), 4),
        "ate_max_m": round(float(ape.get_statistic(metrics.StatisticsType.max)), 4),
        "rpe_rms_m": None,
    }
    if reference.path_length() > RPE_DELTA:
        rpe = metrics.RPE(
            metrics.PoseRelation.translation_part, RPE_DELTA, metrics.Unit.meters, pairs_from_reference=True
        )
        try:
            rpe.process_data(pair)
            out["rpe_rms_m"] = round(float(rpe.get_statistic(metrics.StatisticsType.rmse)), 4)
        except metrics.MetricsException:
            pass  # no pair of poses RPE_DELTA apart within evo's tolerance
    return out


def evo_version() -> str:
    from evo import __version__

    return str(__version__)
