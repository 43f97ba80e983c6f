"""Every tolerance the tests and ``check`` hold the renderers to, each with its reason.
Depth tolerances are relative to the reference distance t; angles in degrees.
"""
from renderers.march import DEFAULTS as _MARCH_DEFAULTS

FLOAT32_EPS = 2.0**-23

# The twins: numpy float64 vs GLSL double run the same operations, so they
# differ only by rounding order (a few float64 ulp of the coordinates, ~|p| <= 2).
TWIN_F64_ATOL = 1e-14
# GLSL float: each fold rounds the point once, but the scale 2**-n undoes the
# doubling, so the DE keeps a few float32 ulp of |p| (|p| <= 4 in the tests).
TWIN_F32_ATOL = 8 * FLOAT32_EPS * 4
# Face normals are the same four unit vectors, rounded to float32 once.
TWIN_NORMAL_ATOL = 2 * FLOAT32_EPS

# A DE may under-estimate but never over-estimate: allow float64 rounding only.
DE_BOUND_ATOL = 1e-12

# Status masks: a pixel whose centre ray passes within a hair of an edge can go
# either way between techniques. Every mismatch must be explained that way
# (see the edge resolution of each method below); none may be left over.
UNEXPLAINED_MISMATCH = 0
# Width of the band around visible status, crease and occlusion edges that is
# left out of the face-interior depth and normal statistics.
EDGE_PX = 1
# "A few edge pixels" (issue: one scene, three renderers), held by the tests at
# n <= 5: measured at most 0.4% of pixels (march vs trace). At n >= 8 nearly
# every pixel is an edge and march's eps thickening alone reaches ~1.2% (all
# explained), so `check` judges each mismatch instead of their number.
EDGE_MISMATCH_FRACTION = 0.01

# trace: Embree intersects in float32; t comes back within a few ulp
# (float32 origins and directions, plus the edge-function solve).
TRACE_DEPTH_REL = 16 * FLOAT32_EPS
# raster: float32 reversed-Z depth (quantum ~2e-7 world units at t ~ 7) plus
# llvmpipe's interpolation of window depth across each triangle; measured p99
# ~1e-6, max ~3e-6 relative at 200x200, n <= 5: allow 8x the measured max.
RASTER_DEPTH_REL = 3e-5
# march: a hit stops at DE < eps * pixel_angle * t; the DE under-estimates by
# up to 3x near edges and the ray may meet the face at a grazing angle, so the
# error is a few eps pixel footprints: bound it by 50 eps pixel angles.
MARCH_DEPTH_FOOTPRINTS = 50
# Normals are face normals from all three: float32 rounding of unit vectors.
NORMAL_DEG = 0.01
# A normal counts as unit length within this (float32 normals are within ~1e-7).
UNIT_NORMAL_ATOL = 1e-3
# Where a method may place an edge, off float64's: a pixel whose centre lies
# that close to a tetrahedron's silhouette may go either way (see
# compare.coverage for the mesh methods, compare.checks for march). Per method,
# by what it resolves:
# - raster: GL snaps each projected vertex to its sub-pixel grid, 2**-bits of a
#   pixel with bits = GL_SUBPIXEL_BITS (asked of GL: llvmpipe says 8), rounding
#   to the nearest grid point, so by up to half a step per axis; before that the
#   float32 vertex transform rounds the position (RASTER_CLIP_ROUNDINGS,
#   bounded per scene by compare.checks.raster_transform_px). A silhouette
#   moves by at most its corners' displacement, sqrt(2) times the per-axis
#   bound. A centre exactly on a snapped edge is given to one side by GL's
#   fill rule (measured: top-left, rows from the top): it then lies within
#   the snap of the true edge, so the model covers it without the rule.
#   Where no GL context can be made the grid is the coarsest the OpenGL spec
#   allows (GL_SUBPIXEL_BITS >= 4).
SPEC_MIN_SUBPIXEL_BITS = 4
# The float32 roundings of a clip coordinate (u = 2**-24 of its terms' sum):
# the matrix entries (1) and a 4-term dot product (4); the divide by w and the
# viewport scale and offset add u-sized roundings of the result (see
# compare.checks.raster_transform_px). Measured against a float32 emulation of
# the transform on 60 random cameras up to 8192 px: at most 0.8 of the bound.
RASTER_CLIP_ROUNDINGS = 5
# - trace: Embree casts float32 rays: the eye rounds by u |eye| per axis (an
#   angle u |eye| / t), the direction by u per component, and the ray/triangle
#   edge tests, computed from the corners relative to the origin, round a few
#   times at the scale of t: each a turn of the ray by ~u. 16 of them, each
#   u (1 + |eye| / t) at the nearest t, bound the turn (measured in
#   compare/CHECK_DIAGNOSIS.md).
TRACE_RAY_ROUNDINGS = 16
# - march: a hit is any point whose DE fell below eps pixel footprints, and the
#   DE under-estimates the distance by up to 3x near edges (measured,
#   tests/scenes/test_de.py), so a ray passing within 3 eps footprints of the
#   solid may hit it: a cone of that half-angle about the centre ray, probed
#   by JITTER_DIRECTIONS rays on its rim.
MARCH_HIT_SLACK = 3.0
JITTER_DIRECTIONS = 16
# The hit threshold march is held to, in pixel footprints: its default. The
# check judges against this, not against the frame's own eps, so a coarse eps
# fails instead of excusing itself.
MARCH_EPS_PX = _MARCH_DEFAULTS["eps"]
# The march's step budget, held likewise to its defaults. The march moves at
# most relax x DE a step and the DE may under-estimate by MARCH_HIT_SLACK, so
# it may take MARCH_HIT_SLACK / relax times the steps of a sphere trace with
# the exact distance; where that passes max_steps before the exact distance
# falls below the hit threshold, the march may run out of steps (UNRESOLVED):
# measured at the 512 default on rays grazing a face 0.05-0.14 degrees from
# edge-on, and on one running for 0.13 units 1-3 eps footprints outside a
# surface (compare/CHECK_DIAGNOSIS.md).
MARCH_MAX_STEPS = _MARCH_DEFAULTS["max_steps"]
MARCH_RELAX = _MARCH_DEFAULTS["relax"]

# GPU colour (raster and march: scenes/glsl/shade.glsl, in double) against the
# host's rule (scenes.shade of scenes.scene.radiance or scenes.lighting.radiance):
# bit for bit where the GPU shades the host's inputs (every bare frame; raster's
# lit frames, shaded in double at the float32 distance). One uint8 level where
# a float32 value comes first: the lit marcher's radiance (float32 points and
# lighting, as it marches) and its glow's exponential (GLSL has no double exp)
# against float64 on the host can round to the other side of a half level.
GPU_COLOUR_LEVELS = 1

# Effects, judged against trace, the reference:
# - shadow masks are compared where both frames hit the same surface (the same
#   ground flag, depths within SAME_SURFACE_REL); a mismatch is explained when
#   trace's shadow boundary lies within the method's shadow resolution of the
#   pixel: march marches the shadow ray to the same eps as its primary rays
#   (its hit point may sit eps footprints off the face: about a pixel at
#   most); raster's shadow map texel (2048 texels across the light's view of
#   the scene) covers up to ~2 screen pixels on the ground at 600x600, and its
#   depth bias moves a boundary by about one more.
SAME_SURFACE_REL = 1e-2
SHADOW_EDGE_PX = {"march": 1.5, "raster": 3.0}
# Mismatches left unexplained after that, as a fraction of judged pixels:
# none may be, beyond a hair (a boundary found through the mask of a 1-pixel
# feature, which dilation of the boundary can miss).
SHADOW_UNEXPLAINED_FRACTION = 2e-3

# The lit marcher's GLSL twins (renderers/glsl/lit_scene.glsl, orbitTrapSierpinski)
# against scenes.lit_de and scenes.de.orbit_trap, in float32:
# - the scene DE: the tile's local point rounds once in float32 (|p| <= 16
#   in the tests: ulp ~2e-6), then the level-n DE keeps a few float32 ulp of
#   that magnitude, as TWIN_F32_ATOL does for |p| <= 4;
LIT_DE_F32_ATOL = 8 * FLOAT32_EPS * 16
# - the orbit trap takes |coordinates| before the 2**-n rescale, so a point's
#   rounding doubles with each fold: TWIN_F32_ATOL times 2**n at the tests'
#   largest level, 4.
ORBIT_TRAP_F32_ATOL = TWIN_F32_ATOL * 2**4
# Soft shadows: march's one-march penumbra (Quilez's min k h / t) against
# trace's area light sampled by N rays. They are different estimates of the
# same visibility: the penumbra assumes the closest approach alone decides it,
# and trace's N = 64 rays carry binomial noise (sd up to 0.06 a pixel). The
# mean error over the judged pixels stays within 0.05 of full light and the
# two rise and fall together (Pearson).
PENUMBRA_MEAN_ABS = 0.05
PENUMBRA_MIN_PEARSON = 0.8
# Ambient occlusion against trace's hemisphere rays (rank correlation over the
# pixels both see on the same surface): the five-sample march and raster's
# SSAO estimate the same occlusion and must track it strongly (Cohen's "large"
# effect, 0.5); the step count is the seed's free proxy, which follows
# grazing rays as much as creases: it must only correlate positively.
AO_MIN_SPEARMAN = 0.5
STEP_AO_MIN_SPEARMAN = 0.0
# Reflections: march's mirror marches against trace's mirror rays, both shaded
# by the same twins, differ where a mirror ray grazes an edge (one technique's
# eps-thick edge against the other's exact one): at most 2 of 255 on average
# and 2% of the pixels by more than 8.
REFLECTION_MEAN_ABS = 2.0
REFLECTION_ABOVE_8 = 0.02
# Refraction: march's refracted marches (inside the solid on -DE) against trace's refracted rays, shaded by the
# same twins. As reflections, they part where a refracted ray grazes an edge (eps-thick against exact) and where
# float32 and float64 round a ray near the critical angle to opposite sides of total internal reflection:
# measured 0.4-1.0 of 255 mean and 0.4-1.2% of pixels above 8 (n = 3, 80 px, depth 1-3); allowed 2 and 3%.
REFRACTION_MEAN_ABS = 2.0
REFRACTION_ABOVE_8 = 0.03
# Depth of field at the same lens points (samplers.lens_points): march's lens marches against trace's lens rays,
# over the whole image (blur crosses silhouettes), so every edge and shadow boundary each lens ray meets counts.
# Measured 0.2-0.4 of 255 mean and 1.0-1.5% above 8 (n = 3, 80 px, 4 lens points, with and without shadows);
# allowed 2 and 3%.
DOF_MEAN_ABS = 2.0
DOF_ABOVE_8 = 0.03
# Orbit trap of a mesh method (the hit point folded by scenes.de.orbit_trap) against march's (the trap of its
# hit point, up to eps off the face): measured 0.2 of 255 mean, 0.04% above 8 (n = 3, 80 px); allowed 1 and 1%.
ORBIT_TRAP_MEAN_ABS = 1.0
ORBIT_TRAP_ABOVE_8 = 0.01
# The dielectric interface's float32 GLSL twin against numpy's: Fresnel's rs and rp divide by sums of cosines,
# so a few float32 ulp of 1 grow to ~1.5e-6 (measured) away from the critical angle; allowed 64 ulp.
DIELECTRIC_F32_ATOL = 64 * FLOAT32_EPS
# Glow of a mesh method (its missed rays sphere-traced with the float64 or double DE) against march's (the
# smallest float32 DE its primary march met), over the whole image: they part where a ray grazes an edge (one
# technique's hit is the other's near miss). Measured 0.2-0.9 of 255 mean, 0.3-1.1% above 8 (n = 3, 80 px, one
# and four copies); allowed 2 and 3%.
GLOW_MEAN_ABS = 2.0
GLOW_ABOVE_8 = 0.03
# Raster's screen-space reflections (one bounce of what the screen shows) against trace's mirror rays: an
# approximation, off where the mirror ray meets what is off screen or hidden (the sky instead) and by the
# buffer's thickness guess. Measured 1.4-1.5 of 255 mean, 4-5% of pixels above 8 (n = 4, 120 px, with and
# without shadows; raster without reflections: 5-6.5 and 14-18%); allowed 3 and 8%.
SSR_MEAN_ABS = 3.0
SSR_ABOVE_8 = 0.08
# Raster's depth blur (dof_method="blur", a post-process approximation) against trace's lens rays: it cannot see
# around what the pinhole view hides, so it is judged by what it gains over the unblurred pinhole frame: at most
# this share of the pinhole frame's whole-image error. Measured 0.52-0.57 (n = 3-4, 72-150 px, aperture
# 0.15-0.3); allowed 0.7.
DOF_BLUR_GAIN = 0.7
