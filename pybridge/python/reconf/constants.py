"""The library's constants and bounds, defined once in Rust and imported here.

``DESIGN_STIFFNESS_RANGE``: the thesis's design range of the SVJ stiffness (section 4.2.2),
N·m/rad; ``MAX_STIFFNESS``: the largest SVJ or tube stiffness any model accepts, N·m/rad;
``MAX_LENGTH_M``: the largest length any model accepts, m; ``M_PER_MM`` and ``J_PER_MJ``: the
unit factors between the thesis's units and SI.
"""

from reconf._native import DESIGN_STIFFNESS_RANGE, J_PER_MJ, M_PER_MM, MAX_LENGTH_M, MAX_STIFFNESS

__all__ = ["DESIGN_STIFFNESS_RANGE", "J_PER_MJ", "M_PER_MM", "MAX_LENGTH_M", "MAX_STIFFNESS"]
