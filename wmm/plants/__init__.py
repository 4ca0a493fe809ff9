"""Plants: the physics that owns the true state (the reduced model; MuJoCo)."""

from wmm.plants.base import Plant
from wmm.plants.model import ModelPlant

__all__ = ["ModelPlant", "Plant"]
