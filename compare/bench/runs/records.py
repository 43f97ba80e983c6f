"""The shape of each record the bench reads back from a file, declared once as a msgspec type, checked at the guarded
door (:func:`compare.inputs.typed`, after the JSON is parsed there). Records stay plain JSON on disk and dicts in
the code that reads them: a type that allows other keys names only those every reader relies on. What only the
renderers can judge (a method's name, its settings, whether a scene fits) is checked after the type, by
``sweep.check_spec``.
"""
from __future__ import annotations

from typing import Annotated, Any, Literal

from msgspec import UNSET, Meta, Struct, UnsetType, field, to_builtins

from ...values import MAX_SIDE

Number = int | float  # not float: a spec's 3 stays 3, so its id (a hash of its JSON) is what it was
Side = Annotated[int, Meta(ge=1, le=MAX_SIDE)]
Size = Annotated[list[Side], Meta(min_length=2, max_length=2, description=f"[width, height], each side from 1 to "
                                                                          f"{MAX_SIDE} pixels, like [600, 600]")]


class CameraSpec(Struct, forbid_unknown_fields=True):
    """A case's camera; a key left out is the cross-check camera's (``case.spec_scene``)."""
    eye: list[Number] | UnsetType = UNSET
    target: list[Number] | UnsetType = UNSET
    fov: Number | UnsetType = UNSET


class CaseSpec(Struct, forbid_unknown_fields=True):
    """One case of a ``--specs`` file: ``method`` and ``n``, every other key defaulted."""
    method: str
    n: int
    group: str = "custom"
    size: Size = field(default_factory=lambda: [600, 600])
    settings: dict[str, Any] = {}
    repeats: Annotated[int, Meta(ge=1, le=1000)] = 3
    warmup: Annotated[int, Meta(ge=0, le=100)] = 1
    camera: CameraSpec = field(default_factory=CameraSpec)
    error: bool = True
    error_samples: Annotated[int, Meta(ge=1, le=10_000_000)] | None = None
    warm: bool = False
    match: bool | None = None

    def filled(self) -> dict:
        """The spec a case runs and its id hashes: defaults filled in; a null key (error_samples, match) left out."""
        return {key: value for key, value in to_builtins(self).items() if value is not None}


class SpecHead(Struct):
    """What every record's spec holds, whoever wrote it (a case's, a camera path's)."""
    method: str
    n: int


class RunRecord(Struct):
    """One line of ``results.jsonl``: a sweep case's run, a camera path's run or its priming."""
    case_id: str
    spec: SpecHead
    round: int | UnsetType = UNSET
    ok: bool | UnsetType = UNSET
    priming: bool | UnsetType = UNSET


class TuningEntry(Struct):
    """One line of the matched cases' eps tuning (``error_budget.TUNED``)."""
    key: str
    tuned: dict[str, Any]


class BenchRecord(Struct):
    """``bench.json`` of ``python -m compare bench``; its section reads the rest (``record_files.tried``)."""
    pairs: list[Any]
    floors: dict[str, Any]
    machine: dict[str, Any]
    gl: dict[str, Any]


class EffectsRecord(Struct):
    """``effects.json`` of ``python -m compare effects``: the matrix and the effects' own tables; its section reads
    the rest (``record_files.tried``)."""
    matrix: list[Any]
    repetition: list[Any]
    lights: list[Any]
    reflections: list[Any]
    ray_budget: list[Any]
    dof: dict[str, Any]
    costs: dict[str, Any]
    n: int
    size: list[Any]
    date: str


class MachineRecord(Struct):
    """A sweep folder's ``machine.json``: what ran it (``sweep.machine``)."""
    cpu: str
    cores: int


Text = Annotated[str, Meta(max_length=400)]
FrameMs = Annotated[float, Meta(gt=0, le=1e7, description="a frame time in milliseconds above 0")]


class BrowserRun(Struct, forbid_unknown_fields=True):
    """One technique at one level in a browser sweep: every frame's time and what it drew."""
    technique: Literal["raster", "march"]
    n: Annotated[int, Meta(ge=0, le=64)]
    frame_ms: Annotated[list[FrameMs], Meta(min_length=1, max_length=100_000)]
    triangles: Annotated[int, Meta(ge=0)] | None = None
    steps_per_pixel: Annotated[float, Meta(ge=0)] | None = None


class BrowserRefusal(Struct, forbid_unknown_fields=True):
    """A level the browser could not draw, and why."""
    technique: Literal["raster", "march"]
    n: Annotated[int, Meta(ge=0, le=64)]
    reason: Text


class BrowserSweep(Struct, forbid_unknown_fields=True):
    """The demo page's browser sweep (its JSON download): raster and march over the levels on the viewer's GPU."""
    kind: Literal["sierpinski-browser-sweep"]
    version: Literal[1]
    date: Text
    user_agent: Text
    renderer: Text
    vendor: Text
    size: Size
    frames: Annotated[int, Meta(ge=1, le=100_000)]
    timer: Literal["gpu", "frame"]
    runs: Annotated[list[BrowserRun], Meta(min_length=1, max_length=1000)]
    refused: Annotated[list[BrowserRefusal], Meta(max_length=1000)] = []
