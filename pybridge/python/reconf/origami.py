"""Origami modules with variable-stiffness joints (chapters 2 and 4).

Units: lengths in millimetres (``*_mm``), angles in radians (``*_rad``, as Table 2.1), SVJ
stiffness in N·m/rad (the thesis's unit; design range 0.4-2.5), energies in joules (``energy_j``), tensions in newtons.

* ``origami_geometry(chirality, preset)``: link lengths and joints of a preset module.
* ``origami_final_shapes(chirality, preset)``: the 8 final shapes of one module (Table 2.1).
* ``origami_sweep(soft, chirality, step_mm, max_mm, preset)``: central-tendon trajectory.
* ``origami_enumerate(chirality, preset)``: all 8^N final shapes of a stack (Fig. 2.6).
* ``origami_solve_central(soft, tendon_mm, chirality, stiffness, preset)``: one
  central-tendon solve; a pull the structure stops short of returns the shape where the
  tendon stops, with ``tendon_mm_achieved`` and ``blocked`` (``"plate_contact"``,
  ``"facet_closed"`` or ``"branch_end"``).
* ``ThreeTendonChain(chirality, k_tube_nm_per_rad, preset).solve(stiffness, tendon_mm)``:
  the three-tendon forward model of section 4.2.1, warm-started from its last solution. Every
  displacement within ``reach_mm`` gets a shape; the result's ``tendon_mm_achieved`` and
  ``blocked`` (per tendon ``None`` or the reason) say where a tendon stopped short, ``snap``
  whether the shape jumped.
"""

from reconf._native import (
    ThreeTendonChain,
    origami_enumerate,
    origami_final_shapes,
    origami_geometry,
    origami_solve_central,
    origami_sweep,
)

__all__ = [
    "ThreeTendonChain",
    "origami_enumerate",
    "origami_final_shapes",
    "origami_geometry",
    "origami_solve_central",
    "origami_sweep",
]
