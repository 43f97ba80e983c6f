"""What is drawn: the Sierpinski tetrahedron (mesh and DE), the camera, the light."""
from .camera import Camera
from .scene import LIGHT, Scene, default_camera, shade

__all__ = ["Camera", "Scene", "LIGHT", "default_camera", "shade"]
