"""What is drawn: the Sierpinski tetrahedron (mesh and DE), the camera, the light."""
from .camera import Camera
from .scene import (
    LIGHT,
    Scene,
    default_camera,
    repetition_camera,
    scene_from_record,
    shade,
    view_camera,
)
from .status import HIT, MISS, STATUS_NAMES, UNRESOLVED

__all__ = ["Camera", "Scene", "scene_from_record", "LIGHT", "default_camera", "view_camera", "repetition_camera", "shade", "MISS", "HIT", "UNRESOLVED", "STATUS_NAMES"]
