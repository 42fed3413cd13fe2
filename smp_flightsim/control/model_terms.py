"""The nominal model terms of the paper's Euler form (Eq. 2), evaluated once per step.

The controllers know Table I's mass properties and the weight m g on the Z row (Eq. 2 omits
gravity, but a controller that did not hold the weight would let the cockpit sink); they do not
know the centre-of-mass offset, the inertia mismatch or friction: those are Delta_D. The SO(3)
controllers use the body form instead (`model.dynamics.inverse_dynamics`).
"""

from __future__ import annotations

import numpy as np

from smp_flightsim.jit import kernel
from smp_flightsim.model.dynamics import Inertia, coriolis, gravity_vector, mass_matrix, mass_matrix_rate


@kernel
def nominal_terms(b: Inertia, x: np.ndarray, xd: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(M_A, f, dM_A/dt, gravity) at the Euler pose x and rate xd with the nominal model."""
    return mass_matrix(b, x), coriolis(b, x, xd), mass_matrix_rate(b, x, xd), gravity_vector(b, x, np.zeros(3))
