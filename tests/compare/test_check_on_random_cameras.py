"""On any camera of ``compare.cameras``' distribution, every method at its defaults passes ``check``, and each of
the six spoiled frames (tests/compare/spoils.py) fails. Hypothesis draws the distribution's ten uniform
numbers (and shrinks them when a camera fails), in a fast set and a slow one (``pytest -m slow``); both draw
the same examples on every run (derandomized), so a failure seen once is seen again.
"""
import os

import numpy as np
import pytest
from hypothesis import HealthCheck, given, note, reject, settings
from hypothesis import strategies as st
from hypothesis.errors import UnsatisfiedAssumption

from compare.cameras import DRAWS, LEVELS, SIDE, scene_from_draws
from compare.checks import check, tolerance
from compare.coverage import TooManyCandidates
from compare.tolerances import NORMAL_DEG
from renderers import OURS, check_feasible, exact, render
from renderers.meshes import MeshTooLarge
from scenes import HIT, Camera
from scenes.sierpinski import FACE_NORMALS

from .spoils import WRONG, wrong_face_normal

# The fast set, in the default run: FAST_EXAMPLES cameras of the whole distribution but small images
# (sides 32..FAST_SIDE[1]) and n 0..FAST_LEVELS[1]; the slow set
# (pytest -m slow tests/compare/test_check_on_random_cameras.py): SLOW_EXAMPLES cameras of the whole
# distribution (sides 32..256, n 0..12).
FAST_EXAMPLES, FAST_SIDE, FAST_LEVELS = 20, (32, 64), (0, 7)
SLOW_EXAMPLES = 300
# The slow set's address space, as a share of the machine's memory (see the test).
SLOW_MEMORY_SHARE = 0.75
# From this level on a method's caches (its level's mesh, buffers, BVH: gigabytes at n = 12) are cleared after it
# draws: check_feasible asks for one method's mesh at a time, and the slow set's process held several (killed for
# memory at 24 GiB after 148 cameras).
CLEAR_FROM_LEVEL = 10

draws = st.lists(st.floats(0.0, 1.0, allow_nan=False), min_size=DRAWS, max_size=DRAWS)
_COMMON = dict(deadline=None, derandomize=True, database=None,
               suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])


def holds(numbers, levels, side, tally=None) -> None:
    """Every method passes on this camera and every spoiled frame of it fails.

    ``tally`` (optional) counts ``{(method, n): [passed, judged, refused]}`` as the cameras go.

    Cameras are handled deliberately where the property does not apply: a degenerate draw (the view along the
    up axis) is refused by ``scenes.Camera`` and rejected (a test below holds that refusal); a camera whose
    exact reference sees nothing must make the check say that nothing was judged, never pass; a spoil that
    changes the frame by no more than the method's own tolerance anywhere (every pixel a hit already, when the
    object fills the image; a one-pixel shift along a face whose depth does not change that way, with no edge
    crossing it) is no spoil there and is skipped, noted; a method that cannot run the camera on this machine
    (a mesh past its memory) is skipped with ``check_feasible``'s reason noted; a frame the check refuses to
    judge (a pixel meeting more tetrahedra than ``compare.coverage.MAX_CANDIDATES``, rays grazing n = 12) is
    counted as refused, noted, and shown in the slow set's table.
    """
    scene = scene_from_draws(numbers, levels=levels, side=side)
    if scene is None:
        reject()  # the view lies along the up axis: Camera refused it (test_a_degenerate_draw_is_refused)
    cam = scene.camera
    note(f"n={scene.n} {cam.width}x{cam.height} eye={cam.eye} target={cam.target} fov={cam.fov}")
    reference = exact.render(scene)
    for method in OURS:
        try:
            check_feasible(method, scene)
            frame = render(method, scene)  # may still refuse: the memory free here moved since the check
        except MeshTooLarge as error:
            note(f"{method} not run: {error}")
            continue
        if scene.n >= CLEAR_FROM_LEVEL:
            from compare.bench.runs.case import clear_caches

            clear_caches()
        counts = [0, 0, 0] if tally is None else tally.setdefault((method, scene.n), [0, 0, 0])
        try:
            verdict = check(frame, reference, scene)
        except TooManyCandidates as refusal:
            note(f"{method} not judged: {refusal}")
            counts[2] += 1
            continue
        if not (reference.status == HIT).any():
            assert not verdict["passed"] and any("not judged" in line for line in verdict["failures"])
            continue
        counts[0], counts[1] = counts[0] + verdict["passed"], counts[1] + 1
        assert verdict["passed"], (method, verdict["failures"])
        rule = tolerance(method, scene)
        for wrong in WRONG:
            arrays = wrong(frame, scene)
            if wrong is wrong_face_normal and _no_face_interior(reference):
                note("no reference pixel shows one face with its neighbours: every normal is on a crease")
                continue
            if wrong is wrong_face_normal and _every_judged_normal_excused(arrays, frame, reference, scene, rule):
                note(f"every {method} normal the check judges is excused after the spoil (the reference's, or a "
                     f"face's within the hit slack): no spoil")
                continue
            if not _tells_apart(arrays, frame, rule):
                note(f"{wrong.__name__} leaves {method}'s frame within its own tolerance: no spoil here")
                continue
            spoiled = check(arrays, reference, scene, tolerances=method)
            assert not spoiled["passed"], f"{wrong.__name__} of {method} passed"


def _no_face_interior(reference) -> bool:
    """Whether no reference pixel shows one face with all 8 neighbours: then every hit is on a crease or a
    silhouette, where a pixel may show either face and the check excuses the normal, so a wrong face's normal
    is no spoil (as at n = 7, 32x32, fov 70, eye 7.9 away: 25 hit pixels, none interior)."""
    from scipy.ndimage import maximum_filter, minimum_filter

    face = np.where(reference.status == HIT, np.argmax(reference.normal @ FACE_NORMALS.T, axis=-1), -1)
    same = (minimum_filter(face, 3, mode="constant", cval=-1) == face) & (maximum_filter(face, 3, mode="constant", cval=-1) == face)
    return not (same & (face >= 0)).any()


def _every_judged_normal_excused(arrays, frame, reference, scene, rule) -> bool:
    """Whether every pixel whose normal the check judges (both hit, the same depth within the method's
    tolerance) keeps an excusable normal after the spoil: within ``NORMAL_DEG`` of the reference's, or the normal
    of a leaf face within the method's hit slack of the frame's hit point (compare.surface.faces_near). Then the
    wrong face is one the method may honestly report (as for march at n = 12 on 32-pixel-wide images, leaves far
    smaller than the slack; or at n = 10, 207x32, fov 15, where the pixels off the slack's faces are all at
    sub-pixel edges, whose normals the check does not judge).
    Only a method with a hit slack (march) can have this: a mesh method decides coverage per triangle."""
    from compare.surface import faces_near

    if rule.coverage:
        return False
    both = (frame.status == HIT) & (reference.status == HIT)
    t_ref = reference.depth.astype(np.float64)
    with np.errstate(invalid="ignore", divide="ignore"):
        same = both & (np.abs(frame.depth.astype(np.float64) - t_ref) <= rule.depth_rel * t_ref)
    rows, cols = np.nonzero(same)
    cam = scene.camera
    t = frame.depth[rows, cols].astype(np.float64)
    points = np.asarray(cam.eye) + t[:, None] * cam.directions(rows, cols)
    near = faces_near(points, scene.n, rule.surface_slack(t, cam.pixel_angle))  # (P, 4)
    spoiled = arrays["normal"][rows, cols].astype(np.float64)
    spoiled /= np.linalg.norm(spoiled, axis=1, keepdims=True)
    truth = reference.normal[rows, cols].astype(np.float64)  # exact: unit
    agrees = np.einsum("ij,ij->i", spoiled, truth) >= np.cos(np.radians(NORMAL_DEG))
    face = np.argmax(spoiled @ FACE_NORMALS.T, axis=1)
    return bool((agrees | near[np.arange(len(rows)), face]).all())


def _tells_apart(arrays, frame, rule) -> bool:
    """Whether a spoil changed the frame by more than the method's own tolerance anywhere.

    Where it did not (every pixel a hit already; a one-pixel shift along a
    face whose depth does not change that way, with no edge crossing it) no
    check can tell the spoiled frame from the real one, so there is nothing to fail.
    """
    status, depth, normal = arrays["status"], arrays["depth"].astype(np.float64), arrays["normal"].astype(np.float64)
    if (status != frame.status).any():
        return True
    hit = frame.status == HIT
    real = frame.depth.astype(np.float64)
    with np.errstate(invalid="ignore"):
        if not (np.abs(depth - real) <= rule.depth_rel * real)[hit].all():
            return True
    unit = normal / np.maximum(np.linalg.norm(normal, axis=-1, keepdims=True), 1e-30)
    real_unit = frame.normal / np.maximum(np.linalg.norm(frame.normal, axis=-1, keepdims=True), 1e-30)
    return bool((np.einsum("ijk,ijk->ij", unit, real_unit)[hit] < np.cos(np.radians(NORMAL_DEG))).any())


@settings(max_examples=FAST_EXAMPLES, **_COMMON)
@given(numbers=draws)
def test_fast_cameras_pass_and_spoiled_frames_fail(gl_context, numbers):
    holds(numbers, FAST_LEVELS, FAST_SIDE)


@pytest.mark.slow
def test_slow_cameras_pass_and_spoiled_frames_fail(gl_context, capsys):
    # Every camera runs (a failure is kept, not raised, so Hypothesis does not stop to shrink it): the pass
    # rate per method and n is printed with -s, and the test fails at the end naming each failing camera.
    # The process's address space capped below the machine's memory: a camera whose renders outgrow it (one grew
    # the set's process to 24 GiB and was OOM-killed after 97 cameras, none of which needs 10 GiB alone) is then a
    # MemoryError kept as a failure naming its camera, not a kill that loses the run.
    import resource

    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    cap = int(SLOW_MEMORY_SHARE * os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    resource.setrlimit(resource.RLIMIT_AS, (cap if hard == resource.RLIM_INFINITY else min(cap, hard), hard))
    tally, failures = {}, []

    @settings(max_examples=SLOW_EXAMPLES, **_COMMON)
    @given(numbers=draws)
    def cameras(numbers):
        try:
            holds(numbers, LEVELS, SIDE, tally)
        except UnsatisfiedAssumption:
            raise  # reject(): Hypothesis draws another camera
        except Exception as error:  # noqa: BLE001  an assertion, or running out of the capped memory (MemoryError, GL's or Embree's)
            failures.append(f"{numbers}: {type(error).__name__}: {str(error).splitlines()[0] if str(error) else ''}")
            with capsys.disabled():  # at once: a run cut short still names what failed
                print(f"\nFAIL {failures[-1][:2000]}", flush=True)
        with capsys.disabled():  # a running total, so a run cut short still says how far it got
            passed, judged, refused = np.sum(list(tally.values()), axis=0) if tally else (0, 0, 0)
            print(f"\r{judged} frames judged, {passed} passed, {refused} refused by the check, "
                  f"{len(failures)} failures", end="", flush=True)

    try:
        cameras()
    finally:
        resource.setrlimit(resource.RLIMIT_AS, (soft, hard))
    with capsys.disabled():
        print("\n" + pass_rates(tally) + "".join(f"\nFAIL {line}" for line in failures))
    assert not failures, failures


def pass_rates(tally: dict) -> str:
    """``{(method, n): [passed, judged, refused]}`` as a table: one row per n, one column per method, and a
    total; a cell says how many frames the check refused to judge where it refused any."""
    def cell(passed, judged, refused):
        return f"{passed}/{judged}" + (f" ({refused} refused)" if refused else "")

    methods = sorted({m for m, _ in tally}, key=OURS.index)
    rows = [f"| n | {' | '.join(methods)} |", "|---|" + "---|" * len(methods)]
    for n in sorted({n for _, n in tally}):
        rows.append(f"| {n} | {' | '.join(cell(*tally[m, n]) if (m, n) in tally else '-' for m in methods)} |")
    totals = (np.sum([v for (other, _), v in tally.items() if other == m], axis=0) for m in methods)
    rows.append(f"| all | {' | '.join(cell(*total) for total in totals)} |")
    return "\n".join(rows)


def test_a_degenerate_draw_is_refused():
    # z = 1 puts the eye on the +y axis; targets jittered by 0 sit at the origin: the view is along up.
    numbers = [1.0, 0.0, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5]
    assert scene_from_draws(numbers) is None
    with pytest.raises(ValueError, match="parallel to the up axis"):
        Camera(eye=(0.0, 5.1, 0.0), target=(0.0, 0.0, 0.0))


def test_the_distribution_spans_its_ranges():
    low, high = scene_from_draws([0.0] * DRAWS), scene_from_draws([1.0 - 1e-12] * DRAWS)
    assert (low.n, low.camera.size, low.camera.fov) == (LEVELS[0], (SIDE[0], SIDE[0]), 15.0)
    assert (high.n, high.camera.size) == (LEVELS[1], (SIDE[1], SIDE[1])) and high.camera.fov == pytest.approx(80.0)
