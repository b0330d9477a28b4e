"""The pressure model of a run, a class chosen once (``[pressure] model``).

Each model has ``solve(st)`` (the pressure of the owned rows and their halo
copies in ``st.pressure``; returns the CG iterations and the relative
residual) and ``correct(st)`` (u^{n+1} and r^{n+1} from it on the fluid rows).

* ``"mps"``: the MPS projection (Koshizuka & Oka 1996): the PPE with P = 0 on
  the free surface, solved and applied by the stepper's own stages;
* ``"mph"``: the compression-only pressure with an implicit bulk viscosity
  of MPH on every particle (``mpsmpi.pressure_mph``); its ``[pressure] wall``
  picks the wall's class: ``"particles"`` (wall particles carry a pressure)
  or ``"smooth"`` (the wall by its mean density, no wall pressure).
"""
from __future__ import annotations


class MpsPressure:
    """The stepper's PPE stage and pressure-gradient correction, unchanged."""

    def __init__(self, sim):
        self.solve = sim._pressure_stage
        self.correct = sim._pressure_correction


def pressure_model(sim):
    """The scene's pressure model for the Simulation ``sim``."""
    if sim.scene.pressure.model == "mph":
        from .pressure_mph import WALLS

        return WALLS[sim.scene.pressure.wall](sim)
    return MpsPressure(sim)
