"""app.display through headless EGL (in a subprocess, one GL scenario per process):
framebuffers uploaded in dirty rectangles read back bit-exact."""
import json

from gui.support import run_scenario


def test_dirty_rect_uploads_read_back_bit_exact():
    proc = run_scenario("display_check.py")
    cases = {c["case"]: c for c in map(json.loads, proc.stdout.splitlines())}
    for size in ("37x23", "256x130", "1x1"):
        for step in ("fresh", "rects", "second", "whole"):
            c = cases[f"{size} {step}"]
            assert c["mismatched"] == 0, c
        assert cases[f"{size} whole"]["uploaded"] == cases[f"{size} whole"]["pixels"]
    # Rectangles hanging over an edge are clipped: 37x23 uploads exactly their overlap with the image.
    areas = [(0, 0, 12, 11), (18, 7, 37, 23), (36, 0, 37, 1), (0, 22, 1, 23)]
    assert cases["37x23 rects"]["uploaded"] == sum((x1 - x0) * (y1 - y0) for x0, y0, x1, y1 in areas)
    assert "2×2" in cases["wrong size"]["error"] and "1×1" in cases["wrong size"]["error"]
