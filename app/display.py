"""The picture on screen: one RGB8 texture the size of the framebuffer and a
full-screen quad, on any moderngl context (a GLFW window or a headless EGL context).

Conventions: images are (H, W, 3) uint8 with row 0 at the top (the core's layout).
Texture row j holds image row j, and the fragment shader flips rows while it fetches
texel for pixel (``texelFetch``, no filtering), so what is drawn is the framebuffer
bit for bit: no scaling, no interpolation, no stretched pixels.
"""
from __future__ import annotations

from collections.abc import Iterable

import moderngl
import numpy as np

_VERTEX = """
#version 330
// A full-screen quad from the vertex id alone: no vertex buffer.
void main() {
    vec2 p = vec2(float(gl_VertexID & 1), float(gl_VertexID >> 1)) * 2.0 - 1.0;
    gl_Position = vec4(p, 0.0, 1.0);
}
"""

_FRAGMENT = """
#version 330
uniform sampler2D image;
uniform ivec2 size;      // the texture's (W, H)
uniform ivec2 origin;    // the viewport's lower-left corner in window pixels
out vec4 colour;
void main() {
    ivec2 p = ivec2(gl_FragCoord.xy) - origin;
    int row = size.y - 1 - p.y;  // image row 0 is the top of the window
    if (p.x >= size.x || row < 0) {
        colour = vec4(0.0, 0.0, 0.0, 1.0);
    } else {
        colour = vec4(texelFetch(image, ivec2(p.x, row), 0).rgb, 1.0);
    }
}
"""

Rect = tuple[int, int, int, int]


class Display:
    """A texture that mirrors the core's framebuffer, drawn as a full-screen quad.

    Parameters
    ----------
    ctx : a moderngl context that is current (GL 3.3 core or later).
    width, height : the texture size in pixels (the framebuffer's, not the window's).
    """

    def __init__(self, ctx: moderngl.Context, width: int, height: int):
        self.ctx = ctx
        self.program = ctx.program(vertex_shader=_VERTEX, fragment_shader=_FRAGMENT)
        self.program["image"].value = 0
        self.vao = ctx.vertex_array(self.program, [])
        self.texture: moderngl.Texture | None = None
        self.resize(width, height)

    @property
    def size(self) -> tuple[int, int]:
        """(W, H) of the texture in pixels."""
        return self.texture.size

    def resize(self, width: int, height: int) -> None:
        """Replace the texture by a black one of W×H pixels (a no-op at the same size)."""
        width, height = int(width), int(height)
        if width < 1 or height < 1:
            raise ValueError(f"display size must be at least 1×1, got {width}×{height}")
        if self.texture is not None:
            if self.texture.size == (width, height):
                return
            self.texture.release()
        self.texture = self.ctx.texture((width, height), 3, alignment=1)
        self.texture.filter = (moderngl.NEAREST, moderngl.NEAREST)
        self.texture.write(bytes(width * height * 3))
        self.program["size"].value = (width, height)

    def upload(self, image: np.ndarray, rects: Iterable[Rect] | None = None) -> int:
        """Copy rectangles of ``image`` into the texture.

        ``image`` is (H, W, 3) uint8 of the texture's size; ``rects`` are (x, y, w, h)
        with x the column and y the row from the top (``ProgressiveRenderer.poll()``);
        None uploads the whole image. Returns the number of pixels uploaded.
        """
        if image.dtype != np.uint8 or image.ndim != 3 or image.shape[2] != 3:
            raise ValueError(f"image must be (H, W, 3) uint8, got {image.shape} {image.dtype}")
        W, H = self.size
        if image.shape[:2] != (H, W):
            raise ValueError(f"image is {image.shape[1]}×{image.shape[0]} but the display is {W}×{H}")
        if rects is None:
            self.texture.write(np.ascontiguousarray(image))
            return W * H
        count = 0
        for x, y, w, h in rects:
            x0, y0 = max(int(x), 0), max(int(y), 0)
            x1, y1 = min(int(x) + int(w), W), min(int(y) + int(h), H)
            if x1 <= x0 or y1 <= y0:
                continue
            # Texture rows are image rows, so the rectangle goes in unflipped.
            block = np.ascontiguousarray(image[y0:y1, x0:x1])
            self.texture.write(block, viewport=(x0, y0, x1 - x0, y1 - y0))
            count += (x1 - x0) * (y1 - y0)
        return count

    def draw(self, viewport: Rect | None = None) -> None:
        """Draw the texture one texel per pixel into the bound framebuffer; ``viewport``
        (x, y, w, h) in GL's bottom-up window pixels, default the texture's size at 0, 0."""
        W, H = self.size
        vp = (0, 0, W, H) if viewport is None else tuple(int(v) for v in viewport)
        self.ctx.viewport = vp
        self.program["origin"].value = (vp[0], vp[1])
        self.texture.use(0)  # moderngl does not bind it for us (a black quad otherwise)
        self.ctx.disable(moderngl.BLEND | moderngl.DEPTH_TEST)
        self.vao.render(moderngl.TRIANGLE_STRIP, vertices=4)

    def release(self) -> None:
        """Free the GL objects (the context must be current)."""
        for obj in (self.texture, self.vao, self.program):
            if obj is not None:
                obj.release()
        self.texture = None
