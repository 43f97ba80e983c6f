"""Depth of field: the whole image against the reference's lens rays, and each technique's error and time against
the lens samples."""
from __future__ import annotations

from renderers.registry import EFFECTS_REFERENCE, effect_support
from scenes import Scene, view_camera
from scenes.effects import parse
from scenes.status import UNRESOLVED

from .... import effects as judge
from .... import tolerances as tol
from ..unit import Effect, Row, image_text, timed, whole_image

NAME = "dof"
ROWS = (Row("dof x8", "dof:0.15@5.75x8"),)


def measure(frame, reference) -> dict:
    """The whole image's error where the frame has depth of field: its blur crosses silhouettes."""
    return whole_image(frame, reference, NAME)


def passes(error: dict) -> bool:
    """A whole-image error against the reference's lens rays at the same lens points within ``DOF_MEAN_ABS``,
    ``DOF_ABOVE_8``."""
    return judge.image_passes(error, tol.DOF_MEAN_ABS, tol.DOF_ABOVE_8)


def blur_passes(blurred: dict, pinhole: dict) -> bool:
    """A depth blur (a post-process approximation) judged by its gain: its whole-image error at most
    ``DOF_BLUR_GAIN`` of the unblurred pinhole frame's."""
    return blurred["mean_abs"] <= tol.DOF_BLUR_GAIN * pinhole["mean_abs"]


def matches(error) -> bool:
    """A matrix cell's error (None where not drawn) whose whole image passes :func:`passes`."""
    whole = (error or {}).get("whole_image")
    return bool(whole) and passes(whole)


def text(error: dict) -> str | None:
    return image_text(error, "whole_image", "whole image") if "whole_image" in error else None


def label(record) -> str:
    """The label of the matrix's depth-of-field row in ``record``."""
    return next(c["effect"] for c in record["matrix"] if c["effect"].startswith(NAME))


# Depth of field on the picture view: a lens of radius APERTURE focused on the target (5.75 along the view axis,
# where the tetrahedron's middle is), the back and the ground blurred; N lens samples against the reference's
# REFERENCE_LENS.
APERTURE, FOCUS = 0.15, 5.75
LENS_SAMPLES = (1, 2, 4, 8, 16)
REFERENCE_LENS = 256
# March's lens marches share one invocation's loop budget: every N here marches with this many steps at most
# (unresolved pixels would show in the error; the rows count them).
DOF_MARCH_STEPS = 192
# Depth of field's own size: its reference (256 lens rays a pixel) took 79 s of the main command at 600x600; at a
# quarter of the pixels it takes a quarter of that (its errors are means over this size's image).
DOF_SIZE = (300, 300)
# The runs at each N, in order, the reference's first: (technique, settings); raster's accumulated lens views and
# its depth blur.
LENS_RUNS = ((EFFECTS_REFERENCE, {}), ("march", {"max_steps": DOF_MARCH_STEPS}), ("raster", {}),
             ("raster", {"dof_method": "blur"}))
# The technique whose way of drawing depth of field the record describes beside the table.
DESCRIBED = "raster"


def convergence(n: int = 6, size=(600, 600), samples=LENS_SAMPLES, reference_samples: int = REFERENCE_LENS,
                repeats: int = 3, progress=print) -> dict:
    """Each technique's image error against the reference's ``reference_samples``-sample frame and its render time,
    against the lens samples N; and each against the reference at the same N (the same lens points)."""
    def scene(count):
        return Scene(n, view_camera(*size), effects=parse(f"dof:{APERTURE}@{FOCUS}x{count}"))

    progress(f"effects: dof reference, {EFFECTS_REFERENCE} x{reference_samples} ...")
    reference, reference_s, _ = timed(EFFECTS_REFERENCE, scene(reference_samples), {}, 1)
    rows = []
    for count in samples:
        frames = {}
        for method, settings in LENS_RUNS:
            progress(f"effects: dof x{count} by {method} ...")
            frame, render_s, _ = timed(method, scene(count), settings, repeats)
            frames.setdefault(method, frame)
            variant = " (blur)" if settings.get("dof_method") == "blur" else ""
            rows.append({"samples": count, "method": method + variant, "render_s": render_s, "settings": settings,
                         "error": judge.whole_image_error(frame, reference),
                         "unresolved": int((frame.status == UNRESOLVED).sum()),
                         **{k: frame.stats.get(k) for k in ("rays_by_kind", "steps_by_kind", "passes_by_kind")
                            if frame.stats.get(k)}})
            if method != EFFECTS_REFERENCE:
                rows[-1]["against_trace"] = judge.whole_image_error(frame, frames[EFFECTS_REFERENCE])
    kind, how = effect_support(DESCRIBED)[NAME]
    return {"aperture": APERTURE, "focus": FOCUS, "reference_samples": reference_samples,
            "reference_render_s": reference_s, "rows": rows, DESCRIBED: {"kind": kind, "how": how},
            "size": list(size)}


UNIT = Effect(NAME, ROWS, measure, text)
