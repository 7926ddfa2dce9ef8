import os

import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
SHARED_SCENES = os.path.join(os.path.dirname(ROOT), "shared", "scenes", "cos426")
ASSETS = os.path.join(ROOT, "assets")
#: the COS 426 example scenes' folder for the checks that take one, where it is present
COS426 = SHARED_SCENES if os.path.isdir(SHARED_SCENES) else None

try:
    from hypothesis import settings

    settings.register_profile("ci", deadline=None, derandomize=True, max_examples=60)
    settings.register_profile("dev", deadline=None, max_examples=60)
    settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "dev"))
except ImportError:  # pragma: no cover
    pass


@pytest.fixture
def cos426_dir():
    if not os.path.isdir(SHARED_SCENES):
        pytest.skip(f"../shared/scenes/cos426 not found beside the project ({SHARED_SCENES})")
    return SHARED_SCENES


@pytest.fixture
def display():
    """A private Xvfb for a test that drives a real window (skips with the reason, or
    fails where CI asks for the GUI tests, if none can be had)."""
    from gui.support import skip_or_fail
    from gui.xserver import Xvfb, missing_tools

    why = missing_tools()
    if why:
        skip_or_fail(why)
    try:
        with Xvfb() as d:
            yield d
    except RuntimeError as exc:
        skip_or_fail(str(exc))
