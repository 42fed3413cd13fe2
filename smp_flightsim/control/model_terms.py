"""The nominal model terms every model-based controller uses, evaluated once per step.

The controllers know Table I's mass properties and the weight m g on the Z row (Eq. 2 omits
gravity, but a controller that did not hold the weight would let the cockpit sink); they do not
know the centre-of-mass offset, the inertia mismatch or friction: those are Delta_D.
"""

from __future__ import annotations

from functools import cached_property

import numpy as np
from numba import njit

from smp_flightsim.control.observer import encoder_motion
from smp_flightsim.model.dynamics import Inertia, coriolis, gravity_vector, inertia, mass_matrix, mass_matrix_rate
from smp_flightsim.model.kinematics import BoundKernel, Geometry, geometry
from smp_flightsim.model.params import MechanicalParams


class NominalModel:
    """Mixin for controller dataclasses with a `mechanical` field: the packed model, computed once."""

    mechanical: MechanicalParams

    @cached_property
    def _geometry(self) -> Geometry:
        return geometry(self.mechanical)

    @cached_property
    def _inertia(self) -> Inertia:
        return inertia(self.mechanical)

    @cached_property
    def _nominal_terms(self) -> BoundKernel:
        """`nominal_terms` of this model, called with (x, xd)."""
        return BoundKernel(nominal_terms, (self._inertia,), (np.zeros(6), np.zeros(6)))

    @cached_property
    def _encoder_motion(self) -> BoundKernel:
        """`observer.encoder_motion` of this model, called with (q_prev, q, qd, theta, psi)."""
        return BoundKernel(encoder_motion, (self._geometry,), (np.zeros(6),) * 3 + (0.0, 0.0))


@njit(cache=True)
def nominal_terms(b: Inertia, x: np.ndarray, xd: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(M_A, f, dM_A/dt, gravity) at pose x and rate xd with the nominal model."""
    return mass_matrix(b, x), coriolis(b, x, xd), mass_matrix_rate(b, x, xd), gravity_vector(b, x, np.zeros(3))

