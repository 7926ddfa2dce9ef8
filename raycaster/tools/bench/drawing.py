"""The viewer's drawing as a load for the bench: what each frame of the viewer costs on
the machine (the changed rectangles uploaded to a texture, a full-screen quad drawn
from it and the frame finished), on a headless OpenGL context of its own (EGL), so
that the orbit figure is measured with the window's CPU use beside the tracing (under a
software OpenGL such as Mesa's llvmpipe that use is the tracing threads' CPU).

Only the benchmark loads this module; without EGL or OpenGL 3.3 ``WindowLoad.open``
says why and the bench measures without it.
"""
from __future__ import annotations

import numpy as np

_VERTEX = """#version 330
out vec2 uv;
void main() {
    vec2 p = vec2(float(gl_VertexID & 1), float(gl_VertexID >> 1));
    uv = vec2(p.x, 1.0 - p.y);
    gl_Position = vec4(2.0 * p - 1.0, 0.0, 1.0);
}
"""
_FRAGMENT = """#version 330
uniform sampler2D image;
in vec2 uv;
out vec4 colour;
void main() { colour = vec4(texture(image, uv).rgb, 1.0); }
"""


class WindowLoad:
    """A W×H texture and framebuffer on a standalone EGL context: ``frame(image,
    rects)`` is one of the viewer's frames."""

    def __init__(self, ctx, width: int, height: int):
        import moderngl

        self.ctx = ctx
        self.texture = ctx.texture((width, height), 3, alignment=1)
        self.texture.filter = (moderngl.NEAREST, moderngl.NEAREST)
        self.fbo = ctx.simple_framebuffer((width, height))
        self.program = ctx.program(vertex_shader=_VERTEX, fragment_shader=_FRAGMENT)
        self.vao = ctx.vertex_array(self.program, [])
        self.frames = 0

    @classmethod
    def open(cls, width: int, height: int) -> tuple[WindowLoad | None, str]:
        """(the load, "") or (None, why there is none)."""
        try:
            import moderngl

            ctx = moderngl.create_standalone_context(backend="egl", require=330)
        except Exception as exc:  # no EGL, no GL 3.3: measured without the drawing
            return None, f"no headless OpenGL context ({type(exc).__name__}: {exc})"
        return cls(ctx, width, height), ""

    def frame(self, image: np.ndarray, rects) -> None:
        """Upload ``rects`` (x, y, w, h) of ``image`` and draw the full-screen quad."""
        import moderngl

        for x, y, w, h in rects:
            self.texture.write(np.ascontiguousarray(image[y:y + h, x:x + w]), viewport=(x, y, w, h))
        self.fbo.use()
        self.texture.use(0)
        self.ctx.disable(moderngl.BLEND | moderngl.DEPTH_TEST)
        self.vao.render(moderngl.TRIANGLE_STRIP, vertices=4)
        self.ctx.finish()
        self.frames += 1

    def release(self) -> None:
        for obj in (self.vao, self.program, self.fbo, self.texture, self.ctx):
            obj.release()
