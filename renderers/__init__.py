"""How it is drawn: each method renders a Scene into the same Frame. ``render(method, scene, **settings)`` is the
one-shot call; ``open(method, n, effects, **settings)`` a renderer you keep across frames
(``renderers.kept``). ``METHODS`` lists ours (raster, trace, march), the exact float64 reference and the
peers.
"""
from .frame import HIT, MISS, UNRESOLVED, Frame
from .kept import Renderer
from .registry import METHODS, OURS, PEERS, check_feasible, check_settings, open, render, render_each

__all__ = ["Frame", "HIT", "MISS", "UNRESOLVED", "METHODS", "OURS", "PEERS", "Renderer", "open", "render",
           "render_each", "check_settings", "check_feasible"]
