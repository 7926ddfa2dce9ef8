"""The viewer's event wiring, by calling the GLFW callbacks directly on GLFW's null
platform (tests/gui/viewer_events.py, one viewer session in its own process), and
the command line's answers where no window can be opened."""
import json
import os
import subprocess
import sys

import pytest
from gui.support import ROOT, run_scenario

CHECKS = [
    "startup", "left_drag_orbits", "drag_to_the_pole_stops_short", "right_drag_pans",
    "shift_left_drag_pans", "wheel_dollies", "keys_change_the_half_angle", "number_keys_set_the_mode",
    "f_fits_and_r_resets", "panel_captures_the_mouse", "double_click_sets_the_target",
    "resize_restarts_at_the_new_size", "dropping_files", "f12_saves_numbered_screenshots",
    "a_failed_render_is_shown_and_the_viewer_goes_on", "motion_over_the_picture_draws_nothing",
    "a_compile_is_shown_with_its_seconds", "h_hides_and_shows_the_panel", "the_up_axis_rebuilds_a_mesh_view",
    "escape_closes_cleanly",
]


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    proc = run_scenario("viewer_events.py", str(tmp_path_factory.mktemp("viewer_events")))
    return {c["check"]: c for c in map(json.loads, proc.stdout.splitlines())}


@pytest.mark.parametrize("name", CHECKS)
def test_event_wiring(session, name):
    assert name in session, f"check {name} did not run; ran {sorted(session)}"
    assert session[name]["ok"], session[name]["detail"]


def _no_display_env():
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    env["PYTHONPATH"] = ROOT
    return env


SHOWCASE = os.path.join(ROOT, "assets", "showcase.scn")


@pytest.mark.parametrize("argv", [["-m", "app"], ["-c", "import sys; from app.cli import main; sys.exit(main([]))"],
                                  ["-c", "import sys; from app.cli import main; sys.exit(main(['view']))"],
                                  ["-m", "app", "--width", "300", SHOWCASE, "--mode", "depth"]])
def test_no_display_is_one_line_and_exit_2(argv):
    # python -m app, raycast with no arguments, raycast view and raycast FILE [options]
    # all reach the window and say in one line why it cannot open.
    proc = subprocess.run([sys.executable, *argv], env=_no_display_env(), cwd=ROOT, capture_output=True,
                          text=True, timeout=60)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert "DISPLAY" in lines[0] and "raycast render" in lines[0] and "Xvfb" in lines[0], lines[0]
    assert "Traceback" not in proc.stderr


def test_bad_input_is_one_line_and_exit_2(tmp_path):
    missing = tmp_path / "nope.scn"
    # raycast view FILE hands any FILE to the viewer, which says why it cannot be read
    proc = subprocess.run([sys.executable, "-m", "app", "view", str(missing)], env=_no_display_env(), cwd=ROOT,
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [f"raycast: error: {missing}: no such file"]
    proc = subprocess.run([sys.executable, "-m", "app", "--screenshot", str(tmp_path / "x.jpg")],
                          env=_no_display_env(), cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and ".png" in proc.stderr and len(proc.stderr.strip().splitlines()) == 1

