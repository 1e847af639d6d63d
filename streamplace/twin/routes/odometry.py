"""Drifting wheel odometry alongside a true path.

Each step between two true poses is split into a rotation, a translation and a second
rotation, and each part is perturbed as in the odometry motion model of Thrun, Burgard and
Fox, *Probabilistic Robotics* (2005), sec. 5.4, Table 5.6 (``sample_motion_model_odometry``,
noise variances ``alpha1 * rot^2 + alpha2 * trans^2`` and ``alpha3 * trans^2 + alpha4 *
rot^2``). On top come two systematic errors that stay fixed for a run, as unequal wheel
radii and a misjudged wheel base give: a translation scale error and a heading drift per
metre. The noisy steps are integrated from the odometry frame's origin, so the error grows
with the distance driven and is zero while the robot stands still.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

F64 = npt.NDArray[np.float64]


@dataclass(frozen=True)
class OdometryConfig:
    """Noise of the simulated wheel odometry."""

    alpha_rot_rot: float = 0.01  # alpha1: rotation variance per squared rotation
    alpha_rot_trans: float = 0.0001  # alpha2: rotation variance per squared metre, rad^2/m^2
    alpha_trans_trans: float = 0.002  # alpha3: translation variance per squared metre
    alpha_trans_rot: float = 0.0002  # alpha4: translation variance per squared rotation, m^2
    scale_sd: float = 0.01  # standard deviation of the run's translation scale error (1 %)
    heading_drift_sd: float = 0.0005  # standard deviation of the run's yaw drift, rad per metre


def drifting_odometry(
    poses: F64, seed: int | Sequence[int], config: OdometryConfig | None = None
) -> F64:
    """Wheel odometry (N, 3) for true poses (N, 3) (x, y in m, yaw in rad), starting at the
    origin of the odometry frame with yaw 0. Deterministic in ``seed``."""
    cfg = config if config is not None else OdometryConfig()
    poses = np.asarray(poses, dtype=np.float64)
    if poses.ndim != 2 or poses.shape[1] != 3:
        raise ValueError("poses must be an (N, 3) array of x, y, yaw")
    n = len(poses)
    out = np.zeros((n, 3))
    if n < 2:
        return out
    rng = np.random.default_rng(seed)
    scale = 1.0 + cfg.scale_sd * float(rng.standard_normal())
    drift = cfg.heading_drift_sd * float(rng.standard_normal())

    d = np.diff(poses[:, :2], axis=0)
    trans = np.hypot(d[:, 0], d[:, 1])
    yaw0 = poses[:-1, 2]
    dyaw = np.angle(np.exp(1j * (poses[1:, 2] - yaw0)))
    moving = trans > 1e-6
    heading = np.where(moving, np.arctan2(d[:, 1], d[:, 0]), yaw0)
    rot1 = np.where(moving, np.angle(np.exp(1j * (heading - yaw0))), 0.0)
    rot2 = dyaw - rot1
    # Table 5.6: sample each part with variance from the motion itself (none at rest).
    sd_rot1 = np.sqrt(cfg.alpha_rot_rot * rot1**2 + cfg.alpha_rot_trans * trans**2)
    sd_trans = np.sqrt(cfg.alpha_trans_trans * trans**2 + cfg.alpha_trans_rot * (rot1**2 + rot2**2))
    sd_rot2 = np.sqrt(cfg.alpha_rot_rot * rot2**2 + cfg.alpha_rot_trans * trans**2)
    noise = rng.standard_normal((n - 1, 3))
    r1 = rot1 + sd_rot1 * noise[:, 0]
    tr = scale * trans + sd_trans * noise[:, 1]
    r2 = rot2 + sd_rot2 * noise[:, 2] + drift * trans

    # Integrate in the odometry frame (a sequential scan, vectorized by cumulative sums:
    # the heading after step k is the sum of all rotations so far).
    theta_mid = np.cumsum(r1 + np.concatenate([[0.0], r2[:-1]]))
    out[1:, 0] = np.cumsum(tr * np.cos(theta_mid))
    out[1:, 1] = np.cumsum(tr * np.sin(theta_mid))
    out[1:, 2] = np.angle(np.exp(1j * np.cumsum(r1 + r2)))
    return out
