import pytest

from renderers import gl


@pytest.fixture(scope="session")
def gl_context():
    try:
        return gl.context()
    except gl.GLUnavailable as error:  # every machine this runs on has Mesa; say so loudly if not
        pytest.fail(str(error))
