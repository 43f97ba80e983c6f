"""Six ways to spoil a real frame, each of which ``compare.checks.check`` must fail. Each takes a Frame and its
Scene and returns a dict of arrays (``as_frame``'s input): depth scaled by 1 + 10x the method's depth
tolerance, NaN depth on every hit, flipped normals, every pixel a hit, the image shifted one pixel, normals of
the wrong face.
"""
import numpy as np

from compare.checks import tolerance
from scenes import HIT
from scenes.sierpinski import FACE_NORMALS


def _arrays(frame):
    return {"depth": frame.depth.copy(), "status": frame.status.copy(), "normal": frame.normal.copy(),
            "method": frame.method}


def scaled_depth(frame, scene):
    out = _arrays(frame)
    out["depth"] = out["depth"] * np.float32(1 + 10 * tolerance(frame.method, scene).depth_rel)
    return out


def nan_depth(frame, scene):
    out = _arrays(frame)
    out["depth"][out["status"] == HIT] = np.nan
    return out


def flipped_normal(frame, scene):
    out = _arrays(frame)
    out["normal"] = -out["normal"]
    return out


def every_pixel_hit(frame, scene):
    out = _arrays(frame)
    out["status"][:] = HIT
    return out


def shifted_one_pixel(frame, scene):
    out = _arrays(frame)
    for key in ("depth", "status", "normal"):
        out[key] = np.roll(out[key], 1, axis=1)
    return out


def wrong_face_normal(frame, scene):
    out = _arrays(frame)
    hit = out["status"] == HIT
    face = np.argmax(out["normal"][hit] @ FACE_NORMALS.T, axis=1)
    out["normal"][hit] = FACE_NORMALS[(face + 1) % 4]
    return out


WRONG = [scaled_depth, nan_depth, flipped_normal, every_pixel_hit, shifted_one_pixel, wrong_face_normal]
