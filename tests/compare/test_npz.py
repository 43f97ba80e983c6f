"""compare.npz: a frame written with its scene reads back with it; hostile files are refused before loading."""
import numpy as np
import pytest

from compare.npz import read_frame, save_frame
from renderers.frame import Frame
from scenes import Camera, Scene, scene_from_record, shade
from scenes.effects import parse


def _frame(width=16, height=12):
    status = np.zeros((height, width), np.uint8)
    status[3, 4] = 1
    normal = np.zeros((height, width, 3), np.float32)
    normal[3, 4] = (0, 0, 1)
    depth = np.where(status == 1, 4.0, np.inf).astype(np.float32)
    return Frame(method="trace", depth=depth, status=status, normal=normal, color=shade(normal, status), stats={})


@pytest.mark.parametrize("effects", [None, "shadows,ao,repeat:4"])
def test_a_frame_reads_back_with_its_scene_and_method(tmp_path, effects):
    scene = Scene(3, Camera(eye=(2.7, 3.1, 3.9), target=(0, -0.15, 0), fov=33.3, width=16, height=12),
                  None if effects is None else parse(effects))
    save_frame(tmp_path / "f.npz", _frame(), scene)
    frame, record, method = read_frame(tmp_path / "f.npz")
    assert method == "trace" and frame.method == "trace"
    assert record == scene.as_record() and scene_from_record(record) == scene
    assert np.array_equal(frame.depth, _frame().depth) and np.array_equal(frame.status, _frame().status)


def test_a_plain_npz_has_no_scene(tmp_path):
    np.savez(tmp_path / "f.npz", depth=_frame().depth, status=_frame().status)
    frame, record, method = read_frame(tmp_path / "f.npz")
    assert record is None and method is None and frame.method == "yours"


def test_a_bad_scene_record_is_refused_naming_the_field():
    with pytest.raises(ValueError, match="lacks fov"):
        scene_from_record({"n": 1, "size": [8, 8], "eye": [4, 1, 1], "target": [0, 0, 0], "effects": None})
    with pytest.raises(ValueError, match="size must be"):
        scene_from_record({"n": 1, "size": 8, "eye": [4, 1, 1], "target": [0, 0, 0], "fov": 40, "effects": None})


def test_a_frame_past_the_side_cap_is_refused_before_numpy_allocates(tmp_path, monkeypatch):
    np.savez(tmp_path / "f.npz", depth=np.zeros((3, 9000), np.float32), status=np.zeros((3, 9000), np.uint8))
    monkeypatch.setattr(np, "load", lambda *a, **k: pytest.fail("np.load ran before the headers were held"))
    with pytest.raises(ValueError, match="is 3x9000"):
        read_frame(tmp_path / "f.npz")
