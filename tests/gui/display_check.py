"""Scenario: app.display on a headless EGL context. Known framebuffers are uploaded in
dirty rectangles, drawn, read back and compared with the expected picture, which is
built here with plain numpy slicing. Prints one JSON object per case on stdout."""
from __future__ import annotations

import json
import sys

import numpy as np

SKIP = 77


def main() -> int:
    try:
        import moderngl

        ctx = moderngl.create_standalone_context(backend="egl", require=330)
    except Exception as exc:  # no libEGL, no GL 3.3: a skip (or a failure in CI)
        print(f"no headless OpenGL 3.3 through EGL: {type(exc).__name__}: {exc}", file=sys.stderr)
        return SKIP
    from app.display import Display

    rng = np.random.default_rng(5)

    def readback(display, W, H):
        fbo = ctx.simple_framebuffer((W, H), components=3)
        fbo.use()
        fbo.clear(0.5, 0.5, 0.5, 1.0)
        display.draw()
        data = np.frombuffer(fbo.read(components=3, alignment=1), np.uint8).reshape(H, W, 3)
        fbo.release()
        return data[::-1]  # GL reads bottom-up; the image has row 0 at the top

    def report(name, got, want, uploaded):
        print(json.dumps({"case": name, "pixels": int(want.shape[0] * want.shape[1]),
                          "mismatched": int(np.any(got != want, axis=2).sum()), "uploaded": uploaded}))

    display = None
    for W, H in [(37, 23), (256, 130), (1, 1)]:
        image = rng.integers(0, 256, (H, W, 3), dtype=np.uint8)
        if display is None:
            display = Display(ctx, W, H)
        else:
            display.resize(W, H)  # a resize starts black, at the new size
        report(f"{W}x{H} fresh", readback(display, W, H), np.zeros_like(image), 0)
        # Dirty rectangles, some overlapping, some hanging over the edges.
        rects = [(0, 0, max(W // 3, 1), max(H // 2, 1)), (W // 2, H // 3, W, H),
                 (W - 1, 0, 5, 1), (-3, H - 1, 4, 9)]
        want = np.zeros_like(image)
        for x, y, w, h in rects:
            x0, y0, x1, y1 = max(x, 0), max(y, 0), min(x + w, W), min(y + h, H)
            want[y0:y1, x0:x1] = image[y0:y1, x0:x1]
        n = display.upload(image, rects)
        report(f"{W}x{H} rects", readback(display, W, H), want, n)
        # A second frame over the first: only its rectangles change.
        image2 = 255 - image
        rect = (W // 4, H // 4, max(W // 2, 1), max(H // 2, 1))
        x, y, w, h = rect
        want[y:y + h, x:x + w] = image2[y:y + h, x:x + w]
        n = display.upload(image2, [rect])
        report(f"{W}x{H} second", readback(display, W, H), want, n)
        n = display.upload(image2)
        report(f"{W}x{H} whole", readback(display, W, H), image2, n)
    try:
        display.upload(np.zeros((2, 2, 3), np.uint8))
    except ValueError as exc:
        print(json.dumps({"case": "wrong size", "error": str(exc)}))
    display.release()
    ctx.release()
    return 0


if __name__ == "__main__":
    sys.exit(main())
