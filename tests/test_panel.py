"""The panel as pure functions: what it says of the compile and the figures, where it
is (the viewer redraws for mouse motion only over it), its up-axis choices, and equal
snapshots for an unchanged state (the viewer redraws only when the snapshot changes)."""
from app import panel
from raycaster.camera import AXES


def test_the_compile_has_its_own_line_only_when_there_was_one():
    s = panel.RenderStats("1 of 4 (8×8 blocks)", 0.5, 1000, 2.0e6, 0.012, None, 0.0)
    lines = panel.stats_lines(s)
    assert lines == ["2.00 Mrays/s   1000 rays", "first frame 12 ms   finished -"]
    s = panel.RenderStats("4 of 4 (1×1 blocks)", 1.0, 5000, 3.0e4, 0.2, 1.5, 12.25)
    lines = panel.stats_lines(s)
    assert lines[-1] == "compiling 12.25 s (not counted above)" and len(lines) == 3
    assert panel.compiling_text(7).endswith("... 7 s") and "first run only" in panel.compiling_text(7)


def test_contains_is_the_rectangle_grown_by_the_margin():
    rect = (8.0, 8.0, 200.0, 100.0)
    assert panel.contains(rect, 8, 8) and panel.contains(rect, 207.9, 107.9)
    assert not panel.contains(rect, 208, 50) and not panel.contains(rect, 7.9, 50)
    assert panel.contains(rect, 210, 50, margin=4) and not panel.contains(rect, 213, 50, margin=4)
    assert not panel.contains(None, 10, 10)


def test_up_choices_are_the_six_axes_and_an_other_value_kept():
    assert panel.up_choices("+Z") == list(AXES) and len(AXES) == 6 and "+Y" in AXES
    assert panel.up_choices("other") == [*AXES, "other"]


def test_an_unchanged_state_gives_an_equal_snapshot_and_a_changed_one_does_not():
    def info(**kw):
        base = dict(options=(("mode", "shaded"), ("aa", False)), half_angle_deg=30.0, file="a.scn", triangles=0,
                    shapes=3, stats=panel.RenderStats("1 of 4", 0.0), size=(640, 480))
        return panel.PanelInfo(**{**base, **kw})

    assert info() == info()
    assert info(compiling_s=3) != info(compiling_s=4)
    assert info(options=(("mode", "depth"), ("aa", False))) != info()
    assert info(stats=panel.RenderStats("1 of 4", 0.25)) != info()
