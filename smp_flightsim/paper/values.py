"""The paper's experimental results (Tables IV and V), for side-by-side reporting.

Values are (RMSE, e_Max): degrees for orientation, metres for position. Table V's I-SMC Y entry
has RMSE > e_Max as printed (impossible); it is reproduced as printed.
"""

from __future__ import annotations

Pair = tuple[float, float]

TABLE_IV: dict[str, dict[str, dict[str, Pair]]] = {
    "step": {
        "pid": {"roll": (0.22, 0.53), "pitch": (0.19, 0.56), "yaw": (0.21, 0.73)},
        "i-smc": {"roll": (0.052, 0.12), "pitch": (0.038, 0.06), "yaw": (0.074, 0.1)},
        "dob-smc": {"roll": (0.026, 0.051), "pitch": (0.015, 0.04), "yaw": (0.072, 0.09)},
    },
    "sine": {
        "pid": {"roll": (5.43, 10.88), "pitch": (2.65, 6.50), "yaw": (2.83, 7.31)},
        "i-smc": {"roll": (1.46, 2.86), "pitch": (1.94, 3.35), "yaw": (0.40, 0.86)},
        "dob-smc": {"roll": (0.65, 1.54), "pitch": (0.53, 1.47), "yaw": (0.22, 0.61)},
    },
}

TABLE_V_POSITION: dict[str, dict[str, Pair]] = {
    "pid": {"x": (2.1e-2, 3.2e-2), "y": (2.3e-2, 3.2e-2), "z": (5e-4, 7e-4)},
    "i-smc": {"x": (6.9e-3, 1.0e-2), "y": (1.6e-2, 1.0e-2), "z": (3.2e-4, 5e-4)},
    "dob-smc": {"x": (5.2e-3, 8e-3), "y": (5.6e-3, 8e-3), "z": (3e-4, 5e-4)},
}

TABLE_V_ROTATION: dict[str, dict[str, Pair]] = {
    "pid": {"roll": (2.91, 4.41), "pitch": (2.25, 4.02), "yaw": (0.55, 1.59)},
    "i-smc": {"roll": (1.53, 3.67), "pitch": (1.22, 2.04), "yaw": (0.11, 0.31)},
    "dob-smc": {"roll": (0.64, 1.37), "pitch": (0.58, 0.89), "yaw": (0.21, 0.42)},
}

# Sec. IV-B: convergence of the step response (s) and delay between command and output (s).
STEP_CONVERGENCE_S = {"pid": 30.0, "i-smc": 15.0, "dob-smc": 10.0}
SINE_DELAY_S = {"pid": 1.0, "i-smc": 0.2, "dob-smc": 0.1}


def paper_key(controller: str) -> str | None:
    """Which of the paper's controllers a controller of ours is compared with."""
    for base in ("dob-smc", "i-smc", "pid"):
        if controller.startswith(base):
            return base
    return None
