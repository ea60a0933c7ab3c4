"""reconf: design, simulate and tune modular reconfigurable robots.

Units at this interface follow the thesis: angles in degrees (``*_deg``), lengths in
millimetres (``*_mm``), energies in millijoules (``*_mj``). Module parameters are given as a
dict of the same unit-named keys as the TOML module files, e.g. ``{"l_e_mm": 21.0}``.
"""

from reconf import _native
from reconf._native import (
    ConvergenceError,
    InfeasibleError,
    InvalidParameterError,
    ReconfError,
    RecordingError,
    SimulationError,
    StateError,
    arm_sequence,
    calibrate,
    energy_landscape,
    feasible_region,
    forward_el,
    inverse_el_angles,
    inverse_el_barriers,
    inverse_el_single,
    phase_diagram,
)

__version__ = _native.__version__

# Registers the Gymnasium environments (reconf/OrigamiReach*-v0, reconf/QuadrupedLocomotion-v0).
from reconf import envs  # noqa: E402

__all__ = [
    "ConvergenceError",
    "InfeasibleError",
    "InvalidParameterError",
    "ReconfError",
    "RecordingError",
    "SimulationError",
    "StateError",
    "arm_sequence",
    "calibrate",
    "energy_landscape",
    "feasible_region",
    "forward_el",
    "inverse_el_angles",
    "inverse_el_barriers",
    "inverse_el_single",
    "envs",
    "phase_diagram",
]
