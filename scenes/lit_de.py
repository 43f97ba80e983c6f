"""Distance estimator of the lit scene (``scenes.effects``): the numpy twin of ``renderers/glsl/lit_scene.glsl``.
The lit scene is the ``copies``-tile grid of tetrahedra (``tile_offsets``) and the ground square, so its DE is
``min(tetra_distance, ground_distance)``.
"""
from __future__ import annotations

import math

import numpy as np

from . import de
from .effects import REPEAT_SPACING, Effects, ground_distance
from .sierpinski import VERTICES

# Half-width of the level-0 tetrahedron's bounding box (its corners are at +-1).
BOX_HALF = float(np.abs(VERTICES).max())


def tile_cells(points, copies: int) -> tuple[np.ndarray, np.ndarray]:
    """Grid cell of each point (clamped) and its local coordinates in that tile.

    Returns
    -------
    cells : (N, 2) float64
        Cell index along x and z, whole numbers from 0 to side - 1.
    local : (N, 3) float64
        The point minus its tile's offset.
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    side = math.isqrt(copies)
    half = (side - 1) / 2.0
    # floor(v + 0.5), not np.round (half to even): the GLSL twin's rounding.
    cells = np.clip(np.floor(p[:, [0, 2]] / REPEAT_SPACING + half + 0.5), 0.0, side - 1.0)
    offsets = (cells - half) * REPEAT_SPACING
    local = p - np.stack([offsets[:, 0], np.zeros(len(p)), offsets[:, 1]], axis=1)
    return cells, local


def neighbour_gap(cells, local, copies: int) -> np.ndarray:
    """Lower bound of the distance to every tile's tetrahedron but the own one (+inf with no neighbour).

    Each other tetrahedron lies in a box of half-width ``BOX_HALF`` about its tile's offset, and differs from
    the own tile by at least one cell along x or z, so its distance is at least the gap along that axis to the
    adjacent neighbour's box, ``REPEAT_SPACING - BOX_HALF - |q|`` on that side (q the local coordinate), taken
    only on sides where a neighbour exists.
    """
    side = math.isqrt(copies)
    gap = np.full(len(local), np.inf)
    reach = REPEAT_SPACING - BOX_HALF  # how far the neighbour's box starts from the own tile's offset
    for column, axis in ((0, 0), (1, 2)):
        gap = np.where(cells[:, column] > 0, np.minimum(gap, reach + local[:, axis]), gap)
        gap = np.where(cells[:, column] < side - 1, np.minimum(gap, reach - local[:, axis]), gap)
    return gap


def tetra_distance(points, n: int, copies: int = 1, shape: str = "planes") -> np.ndarray:
    """DE of the repeated tetrahedra: the own tile's level-n DE, capped by :func:`neighbour_gap`.

    Limited domain repetition: a point is moved into the tile of its grid cell (the cell index clamped to the
    grid, so only ``copies`` tiles exist) and the level-n DE is taken there. That alone can over-estimate: a
    point near its cell's side may be nearer a neighbour's tetrahedron than its own, hence the cap. Both terms
    are lower bounds, so their minimum is one too.
    """
    shape_in = np.shape(points)[:-1]
    cells, local = tile_cells(points, copies)
    d = de.distance(local, n, shape)
    if copies > 1:
        d = np.minimum(d, neighbour_gap(cells, local, copies))
    return d.reshape(shape_in)


def scene_distance(points, n: int, effects: Effects, shape: str = "planes") -> tuple[np.ndarray, np.ndarray]:
    """DE of the whole lit scene, float64, never more than the true distance.

    Parameters
    ----------
    points : (..., 3) array_like
        Query points, world units.
    n : int
        Level of every tetrahedron.
    effects : Effects
        Its ``copies`` sets the grid and the ground's size.
    shape : {"planes", "exact"}
        The tetrahedron DE's final distance (see ``scenes.de``).

    Returns
    -------
    distance : (...) float64
    on_ground : (...) bool
        The ground is nearer than every tetrahedron (the GLSL twin's rule).
    """
    tetra = tetra_distance(points, n, effects.copies, shape)
    ground = ground_distance(points, effects.copies)
    return np.minimum(tetra, ground), ground < tetra
