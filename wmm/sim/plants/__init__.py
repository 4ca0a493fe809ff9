"""Plants: the physics that owns the true state (the reduced model; MuJoCo)."""

from wmm.sim.plants.base import Plant
from wmm.sim.plants.model import ModelPlant

__all__ = ["ModelPlant", "Plant"]
