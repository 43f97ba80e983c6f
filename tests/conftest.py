"""What every room's tests share: the ``gl`` and ``slow`` markers, the GL context, the ``method`` fixture.
``gl``: the test needs an OpenGL 4.5 context through EGL (where none can be made it is skipped with the reason
and how to install Mesa; asking for the ``gl_context`` fixture marks a test ``gl``); ``slow``: left out of the
default run (``pytest -m slow`` runs them). Compiled code (trace's kernel, the bench's floor) is cached in a
folder made for the session and removed after it: tests write only to temp folders.
"""
import atexit
import functools
import os
import shutil
import tempfile

import pytest

from renderers import native

if not os.environ.get(native.CACHE_ENV):
    os.environ[native.CACHE_ENV] = tempfile.mkdtemp(prefix="sierpinski-native-")
    atexit.register(shutil.rmtree, os.environ[native.CACHE_ENV], True)

from renderers import OURS, gl
from renderers.registry import GL_METHODS


@functools.lru_cache(maxsize=1)
def gl_unavailable() -> str | None:
    """Why no GL context can be made here, or None when one can."""
    try:
        gl.context()
    except gl.GLUnavailable as error:
        return str(error)
    return None


def pytest_collection_modifyitems(config, items):
    for item in items:
        if "gl_context" in getattr(item, "fixturenames", ()):
            item.add_marker(pytest.mark.gl)
        if item.get_closest_marker("gl") is not None and gl_unavailable():
            item.add_marker(pytest.mark.skip(reason=f"no GL here: {gl_unavailable()}"))


@pytest.fixture(scope="session")
def gl_context():
    """The process's EGL context (tests asking for it are skipped where there is none)."""
    reason = gl_unavailable()
    if reason:
        pytest.skip(f"no GL here: {reason}")
    return gl.context()


@pytest.fixture(params=[pytest.param(m, marks=[pytest.mark.gl] if m in GL_METHODS else []) for m in OURS])
def method(request):
    """Each of our techniques in turn: raster, trace, march."""
    return request.param
