"""Pinhole camera: the one ray convention every renderer follows (:meth:`Camera.directions`), with the thin
lens's rays beside it.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

UP = np.array([0.0, 1.0, 0.0])
# Cosine above which the view direction counts as "straight along up": the
# cross product f x up then loses more than half of float64's digits.
_PARALLEL_COS = 1.0 - 1e-9
# The finest turn of a float32 unit vector: its components near 1 are spaced
# 2**-23 apart. Trace and march cast float32 rays and raster projects with a
# float32 matrix, so a pixel narrower than this angle cannot be told from its
# neighbour by any of them (fov 1e-300 rendered float32 noise; 5e-324 divided by zero).
MIN_PIXEL_ANGLE = 2.0**-23
# The vertical field of view lies in the open interval (0, MAX_FOV) degrees: a pinhole's image plane sees less
# than a half space.
MAX_FOV = 180.0


@dataclass(frozen=True)
class Camera:
    """A pinhole camera looking from ``eye`` at ``target``.

    Parameters
    ----------
    eye, target : sequence of 3 floats
        World-space positions. They must differ, and the view direction must
        not be parallel to the up axis (0, 1, 0).
    fov : float
        Vertical field of view in degrees, in the open interval (0, 180), wide
        enough that a pixel spans at least ``MIN_PIXEL_ANGLE`` radians.
    width, height : int
        Image size in pixels, each at least 1.
    """

    eye: tuple
    target: tuple
    fov: float = 40.0
    width: int = 600
    height: int = 600

    def __post_init__(self):
        eye = _vec3(self.eye, "eye")
        target = _vec3(self.target, "target")
        object.__setattr__(self, "eye", tuple(float(v) for v in eye))
        object.__setattr__(self, "target", tuple(float(v) for v in target))
        fov = self.fov
        if isinstance(fov, bool) or not isinstance(fov, (int, float, np.integer, np.floating)):
            raise ValueError(f"fov must be a number of degrees in (0, {MAX_FOV:g}), got {fov!r} "
                             f"({type(fov).__name__}): pass e.g. fov=40")
        if not (0.0 < float(fov) < MAX_FOV) or not np.isfinite(fov):
            raise ValueError(f"fov must be in (0, {MAX_FOV:g}) degrees, got {fov}: pass e.g. fov=40")
        object.__setattr__(self, "fov", float(fov))
        for name in ("width", "height"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) \
                    or int(value) != value or value < 1:
                raise ValueError(f"{name} must be a positive whole number of pixels, got {value!r}")
            object.__setattr__(self, name, int(value))
        if not self.pixel_angle >= MIN_PIXEL_ANGLE:
            lowest = float(np.degrees(2.0 * np.arctan(MIN_PIXEL_ANGLE * self.height / 2.0)))
            raise ValueError(f"fov {fov:g} degrees makes a pixel of a {self.height} px high image "
                             f"{self.pixel_angle:.3g} rad, below float32's finest turn of a ray "
                             f"({MIN_PIXEL_ANGLE:.3g} rad): pass a fov of at least {lowest:.2g} degrees")
        view = target - eye
        length = np.linalg.norm(view)
        if length == 0.0:
            raise ValueError("eye equals target: move the eye away from the target")
        if abs(view @ UP) / length > _PARALLEL_COS:
            raise ValueError(
                "the view direction is parallel to the up axis (0,1,0): "
                "move the eye off the vertical line through the target"
            )

    @property
    def size(self) -> tuple[int, int]:
        """(width, height) in pixels."""
        return self.width, self.height

    def basis(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return the float64 orthonormal frame ``(f, r, u)``."""
        eye = np.asarray(self.eye)
        f = np.asarray(self.target) - eye
        f = f / np.linalg.norm(f)
        r = np.cross(f, UP)
        r = r / np.linalg.norm(r)
        u = np.cross(r, f)
        return f, r, u

    @property
    def tan_half_fov(self) -> float:
        return float(np.tan(np.radians(self.fov) / 2.0))

    @property
    def pixel_angle(self) -> float:
        """Angular height of one pixel at the image centre, in radians (small-angle)."""
        return 2.0 * self.tan_half_fov / self.height

    def directions(self, rows=None, cols=None) -> np.ndarray:
        """Unit float64 ray directions.

        Pixel (row ``i`` from the top, column ``j``) looks along ``normalize(f + x*r + y*u)`` with ``x = ((j +
        0.5) / W * 2 - 1) * tan(fov/2) * W / H`` and ``y = (1 - (i + 0.5) / H * 2) * tan(fov/2)``, where ``f =
        normalize(target - eye)``, ``r = normalize(f x up)``, ``u = r x f``.

        Parameters
        ----------
        rows, cols : array_like of int, optional
            Pixel coordinates to generate; by default every pixel, returned
            with shape (H, W, 3). With both given (same shape S), shape S + (3,).
        """
        if rows is None and cols is None:
            return self._all_directions()
        if rows is None or cols is None:
            raise ValueError("pass both rows and cols, or neither")
        rows = np.asarray(rows, dtype=np.float64)
        cols = np.asarray(cols, dtype=np.float64)
        f, r, u = self.basis()
        t = self.tan_half_fov
        x = ((cols + 0.5) / self.width * 2.0 - 1.0) * t * self.width / self.height
        y = (1.0 - (rows + 0.5) / self.height * 2.0) * t
        d = f + x[..., None] * r + y[..., None] * u
        # The same arithmetic as the whole-image path, so both give the same bits.
        return d * (1.0 / np.sqrt(1.0 + x**2 + y**2))[..., None]

    def _xy(self):
        """Image-plane coordinates of the pixel centres: x per column (W,), y per row (H,)."""
        t = self.tan_half_fov
        x = ((np.arange(self.width) + 0.5) / self.width * 2.0 - 1.0) * t * self.width / self.height
        y = (1.0 - (np.arange(self.height) + 0.5) / self.height * 2.0) * t
        return x, y

    def axis_cosines(self) -> np.ndarray:
        """(H, W) cosine between each pixel's ray and the view axis: 1 / |(1, x, y)|, as f, r, u are orthonormal."""
        x, y = self._xy()
        return 1.0 / np.sqrt(1.0 + x[None, :] ** 2 + y[:, None] ** 2)

    def lens_rays(self, lens_point, aperture: float, focus: float) -> tuple[np.ndarray, np.ndarray]:
        """The thin lens's rays through one lens point: the origin (3,) and unit directions (H, W, 3).

        The lens is the disk of radius ``aperture`` about the eye in the
        image plane's (r, u) directions; ``lens_point`` (2,) is a point of the
        unit disk. Every ray of pixel (i, j) passes through the pinhole ray's
        point at distance ``focus`` along the view axis, ``eye + focus (f +
        x r + y u)``, so its direction is the pinhole's with (x, y) shifted by
        ``aperture * lens_point / focus``: a sheared frustum (raster's
        accumulation draws exactly that).
        """
        lx, ly = (float(v) for v in np.asarray(lens_point, dtype=np.float64).reshape(2))
        f, r, u = self.basis()
        origin = np.asarray(self.eye) + aperture * (lx * r + ly * u)
        x, y = self._xy()
        x, y = x - aperture * lx / focus, y - aperture * ly / focus
        d = f + x[None, :, None] * r + y[:, None, None] * u
        d /= np.sqrt(1.0 + x[None, :] ** 2 + y[:, None] ** 2)[..., None]
        return origin, d

    def _all_directions(self) -> np.ndarray:
        # Separable: x varies by column, y by row, and |f + x r + y u| = sqrt(1 + x^2 + y^2),
        # so no meshgrid and no per-pixel norm (the full image is on every renderer's clock).
        f, r, u = self.basis()
        x, y = self._xy()
        d = f + x[None, :, None] * r + y[:, None, None] * u
        d *= self.axis_cosines()[..., None]
        return d


def _vec3(value, name) -> np.ndarray:
    try:
        v = np.asarray(value, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be three numbers, got {value!r}") from None
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise ValueError(f"{name} must be three finite numbers, got {value!r}")
    return v
