"""Actuation and odometry noise (off by default), modelled on the LoCoBot robot.

Actuation: PyRobot's measured LoCoBot noise model with the ILQR controller, as published in
habitat-sim (``habitat_sim/agent/controls/pyrobot_noisy_controls.py``; please cite PyRobot,
Murali et al. 2019) and used by Active Neural SLAM and OccAnt. Each action adds a sample of
truncated Gaussians (each truncated at 3 standard deviations; the first component of a
forward step also at -0.95 x the step, so the robot always moves forward):

=============== ========================================== ===================================
action          translation noise (forward, lateral) m     rotation noise rad
=============== ========================================== ===================================
MOVE_FORWARD    mean (0.014, 0.009), var (0.006, 0.005)    mean 0.008, var 0.004
TURN_LEFT/RIGHT mean (0.003, 0.003), var (0.002, 0.003)    mean 0.023, var 0.012
=============== ========================================== ===================================

(The published figures are variances: standard deviations 7.7 / 7.1 cm and 3.6 deg for a
forward step, 4.5 / 5.5 cm and 6.3 deg for a turn.) As in habitat-sim, a turn's rotation
noise has the sign of the turn, so turns overshoot on average. Everything scales with the
``actuation`` multiplier. A noisy displacement is still collision-checked.

Odometry: the ``pose`` sensor integrates the *true* per-step motion (in the agent frame)
plus zero-mean Gaussian noise of standard deviation ``odometry`` x (0.01 m forward, 0.01 m
lateral, 0.5 deg heading) per step. This part is our assumption: ANS's fitted LoCoBot
sensor model is not published in a form we can ship. Measures always use the true pose.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.stats import truncnorm

from pointnav_env import se2

FORWARD_TRANSLATION = ((0.014, 0.006), (0.009, 0.005))  # (mean, variance) per component
FORWARD_ROTATION = (0.008, 0.004)
TURN_TRANSLATION = ((0.003, 0.002), (0.003, 0.003))
TURN_ROTATION = (0.023, 0.012)
ODOMETRY_STD = (0.01, 0.01, math.radians(0.5))  # forward m, lateral m, heading rad


@dataclass(frozen=True)
class NoiseConfig:
    """Multipliers: 0 = noise-free (the default), 1 = LoCoBot."""

    actuation: float = 0.0
    odometry: float = 0.0

    def __post_init__(self) -> None:
        if self.actuation < 0 or self.odometry < 0:
            raise ValueError(f"noise multipliers must be >= 0, got {self}")

    @property
    def enabled(self) -> bool:
        return self.actuation > 0 or self.odometry > 0


def truncated_normal(rng: np.random.Generator, mean: float, var: float,
                     low: float | None = None) -> float:
    """One sample of N(mean, var) truncated to [mean - 3 sd, mean + 3 sd] (and >= low).

    Exact rejection sampling from the untruncated normal: every truncation used here keeps
    more than 95 % of the mass, so this takes about one draw, and is ~100x faster per sample
    than ``scipy.stats.truncnorm.rvs`` (what the tests compare the statistics with)."""
    sd = math.sqrt(var)
    a, b = -3.0, 3.0
    if low is not None:
        a = max(a, (low - mean) / sd)
    if a >= b:
        raise ValueError(f"empty truncation: low={low} is above mean + 3 sd for N({mean}, {var})")
    if norm_mass(a, b) < 0.05:  # rejection would be slow; never the case for LoCoBot figures
        return float(truncnorm.rvs(a, b, loc=mean, scale=sd, random_state=rng))
    while True:
        z = rng.standard_normal()
        if a <= z <= b:
            return mean + sd * float(z)


def norm_mass(a: float, b: float) -> float:
    """Mass of the standard normal in [a, b]."""
    return 0.5 * (math.erf(b / math.sqrt(2)) - math.erf(a / math.sqrt(2)))


def actuation_delta(rng: np.random.Generator, forward: float, turn: float, multiplier: float
                    ) -> tuple[float, float, float]:
    """(forward m, lateral m (left), yaw rad) actually executed for a commanded forward step
    ``forward`` (m) or turn ``turn`` (rad, CCW positive), one of them zero."""
    if multiplier <= 0:
        return forward, 0.0, turn
    if forward != 0:
        (fm, fv), (lm, lv) = FORWARD_TRANSLATION
        df = truncated_normal(rng, fm, fv, low=-0.95 * abs(forward))
        dl = truncated_normal(rng, lm, lv)
        dyaw = truncated_normal(rng, *FORWARD_ROTATION)
        sign = math.copysign(1.0, forward)
        return forward + sign * multiplier * df, sign * multiplier * dl, multiplier * dyaw
    (fm, fv), (lm, lv) = TURN_TRANSLATION
    df, dl = truncated_normal(rng, fm, fv), truncated_normal(rng, lm, lv)
    dyaw = truncated_normal(rng, *TURN_ROTATION, low=-0.95 * abs(turn))
    sign = math.copysign(1.0, turn + 1e-12)
    return multiplier * df, multiplier * dl, turn + sign * multiplier * dyaw


class Odometry:
    """Dead reckoning from noisy per-step motion estimates, in the world frame."""

    def __init__(self, multiplier: float) -> None:
        self.multiplier = float(multiplier)
        self.pose = np.zeros(3)

    def reset(self, x: float, y: float, yaw: float) -> None:
        self.pose = np.array([x, y, yaw], float)

    def update(self, before: tuple[float, float, float], after: tuple[float, float, float],
               rng: np.random.Generator) -> np.ndarray:
        """Integrate the true motion ``before`` -> ``after`` (world poses) seen in the agent
        frame, plus noise; returns the estimated world pose (x, y, yaw)."""
        step = se2.relative(before, after)  # (forward, lateral, dyaw) in the agent frame
        if self.multiplier > 0:
            step = step + rng.normal(0.0, 1.0, 3) * np.array(ODOMETRY_STD) * self.multiplier
        self.pose = se2.compose(self.pose, step)
        return self.pose
