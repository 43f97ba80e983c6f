"""How it is drawn: raster (moderngl), trace (Embree), march (GLSL DE); each returns a Frame."""
from .frame import HIT, MISS, UNRESOLVED, Frame

__all__ = ["Frame", "HIT", "MISS", "UNRESOLVED"]
