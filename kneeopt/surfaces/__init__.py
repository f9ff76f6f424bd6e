"""Surfaces of bones and cartilage in a body frame: read (trimesh), cropped, split by compartment, and the
signed distance between two articular sheets (checked against coal's mesh distance)."""

from .contact import ArticularGap, CompartmentGap
from .mesh import Surface, read_surface

__all__ = ["ArticularGap", "CompartmentGap", "Surface", "read_surface"]
