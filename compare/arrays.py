"""Array validation shared by the metrics and the maps: each raises a ValueError that says what to pass."""
from __future__ import annotations

import numpy as np

from scenes.status import HIT, MISS, UNRESOLVED


def image_array(x, name: str, ndim: int, channels: int | None = None) -> np.ndarray:
    x = np.asarray(x)
    if x.ndim != ndim or (channels is not None and x.shape[-1] != channels):
        want = "(H, W)" if ndim == 2 else f"(H, W, {channels})"
        raise ValueError(f"{name} must have shape {want}, got {x.shape}")
    if x.shape[0] == 0 or x.shape[1] == 0:
        raise ValueError(f"{name} is empty (shape {x.shape}): pass an image at least 1x1")
    return x


def same_shape(a: np.ndarray, b: np.ndarray, names: str) -> None:
    if a.shape != b.shape:
        raise ValueError(f"{names} differ in shape: {a.shape} vs {b.shape}; "
                         "render both at the same camera size")


def mask_array(mask, shape: tuple, name: str = "mask") -> np.ndarray:
    if mask is None:
        return np.ones(shape, dtype=bool)
    mask = np.asarray(mask)
    if mask.shape != shape:
        raise ValueError(f"{name} has shape {mask.shape}, expected {shape} (one flag per pixel)")
    if mask.dtype != bool:
        raise ValueError(f"{name} must be a boolean array, got dtype {mask.dtype}: "
                         "pass e.g. status == 1")
    return mask


def status_array(x, name: str) -> np.ndarray:
    x = image_array(x, name, 2)
    if not np.isin(x, (MISS, HIT, UNRESOLVED)).all():
        bad = np.unique(x[~np.isin(x, (MISS, HIT, UNRESOLVED))])[:5]
        raise ValueError(f"{name} may only hold 0 (miss), 1 (hit) or 2 (unresolved); "
                         f"found {bad.tolist()}")
    return x.astype(np.uint8)


def summary_stats(values: np.ndarray, prefix: str) -> dict:
    """median / mean / p99 / max of a 1-D sample, nan when it is empty."""
    if values.size == 0:
        nan = float("nan")
        return {f"{prefix}_median": nan, f"{prefix}_mean": nan, f"{prefix}_p99": nan, f"{prefix}_max": nan}
    return {f"{prefix}_median": float(np.median(values)), f"{prefix}_mean": float(values.mean()),
            f"{prefix}_p99": float(np.percentile(values, 99)),
            f"{prefix}_max": float(values.max())}



def frame_fields(frame, name: str) -> dict:
    """Pull depth/status (required) and normal/color (optional) off a Frame,
    any object with those attributes, or a dict with those keys."""
    get = frame.get if isinstance(frame, dict) else (lambda k: getattr(frame, k, None))
    out = {k: get(k) for k in ("depth", "status", "normal", "color", "method")}
    missing = [k for k in ("depth", "status") if out[k] is None]
    if missing:
        raise ValueError(f"{name} has no {' or '.join(missing)}: pass a renderers.Frame, an "
                         "object with .depth and .status, or a dict with those keys")
    return out
