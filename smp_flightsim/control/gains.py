"""The controllers' gains: Table III of the paper, and the default DOB-SMC's tuning.

Position (orientation) where they differ; SI units.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class AxisGains:
    """One set of Table III gains, for either position or orientation."""

    position: float
    orientation: float

    def per_axis(self) -> np.ndarray:
        """The gain for the six axes of x: position gain on X, Y, Z, orientation on phi, theta, psi."""
        return np.array([self.position] * 3 + [self.orientation] * 3)


@dataclass(frozen=True)
class DobSmcGains:
    """Table III, DOB-SMC and its observer (Eqs. 3, 5-6). Position (orientation) where they differ."""

    lambda0: float = 3.0
    lambda1: float = 1.0
    lambda2: float = 1.0
    lipschitz: float = 10.0  # L_i, i = 1..6
    k1: AxisGains = field(default_factory=lambda: AxisGains(2.8, 4.0))
    p: AxisGains = field(default_factory=lambda: AxisGains(19 / 23, 27 / 29))
    rho_d: float = 3.0
    c1: float = 3.2
    c2: AxisGains = field(default_factory=lambda: AxisGains(9.0, 4.0))


# rho_D of the SO(3) sliding-mode controllers (N m). Theorem 1 needs rho_D above the dynamic
# uncertainty |Delta_D|. Table III's 3 N m covers the rig preset near level flight, where its
# centre-of-mass offset (2 mm below the centre) pulls nothing; through every attitude that offset
# pulls up to m g r = 150 * 9.81 * 0.002 = 2.94 N m, plus 1.5 N m of friction: 4.44 N m, rounded
# up. Measured with DOB-SMC on the rig preset (seeds 0-5): loop e_Max 0.37-0.50 deg against
# 0.53-1.00 deg with 3 N m; step-roll 0.071/0.205 deg against 0.098/0.285. The paper's Euler
# forms keep Table III's 3 N m.
RHO_D_ALL_ATTITUDES = 5.0


@dataclass(frozen=True)
class DobSmcTuning:
    """The default DOB-SMC's tuning as a point of `paper.tuning.GRID`: c1, c2 and k1 as
    multiples of Table III's (position, orientation) values, and its estimator's jerk density
    (rad^2/s^5); p and rho_D as `DobSmcGains` / `RHO_D_ALL_ATTITUDES`."""

    c1: float
    c2_scale: float
    k1_scale: float
    jerk_density: float

    def gains(self) -> DobSmcGains:
        t3 = DobSmcGains()
        return DobSmcGains(
            c1=self.c1,
            c2=AxisGains(t3.c2.position * self.c2_scale, t3.c2.orientation * self.c2_scale),
            k1=AxisGains(t3.k1.position * self.k1_scale, t3.k1.orientation * self.k1_scale),
            rho_d=RHO_D_ALL_ATTITUDES,
        )


# Chosen by `paper.tuning` (`launch.py tune`): the lowest cost over the training set.
DOB_SMC_TUNED = DobSmcTuning(c1=12.0, c2_scale=15.0, k1_scale=27.0, jerk_density=0.01)


@dataclass(frozen=True)
class IsmcGains:
    """Table III, integral sliding-mode control (Eqs. 15-16)."""

    c1: AxisGains = field(default_factory=lambda: AxisGains(3.7, 3.2))
    c2: AxisGains = field(default_factory=lambda: AxisGains(10.0, 6.0))
    rho_d: float = 3.0


@dataclass(frozen=True)
class PidGains:
    """Table III, cascade PID (Eq. 14)."""

    k1p: AxisGains = field(default_factory=lambda: AxisGains(1.0, 0.95))
    k2p: AxisGains = field(default_factory=lambda: AxisGains(1.0, 0.8))
    k2i: AxisGains = field(default_factory=lambda: AxisGains(0.001, 0.001))
    k2d: AxisGains = field(default_factory=lambda: AxisGains(0.006, 0.05))
