"""Force models, one module each; importing this package registers them all."""

from motes.systems.forces import anchors, buoyancy, drag, pairwise_gravity, springs, uniform_gravity

__all__ = ["anchors", "buoyancy", "drag", "pairwise_gravity", "springs", "uniform_gravity"]
