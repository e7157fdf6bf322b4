"""Depth-only rendering with Mesa's llvmpipe (OpenGL on the CPU) through moderngl and EGL.

This is the reference the softrice rasterizer is timed against: the same clip-space positions
(uploaded as float32 ``vec4``), the same faces (``uint32`` indices), a vertex shader that passes
the positions through, an empty fragment shader, a depth-only framebuffer (one 24-bit depth
texture, no colour), depth test LESS and a depth clear to 1.0. With ``ids=True`` the framebuffer
also has an R32I colour texture and the fragment shader writes ``gl_PrimitiveID`` into it: the
visibility buffer (depth + triangle id) that softrice's default ``rasterize()`` call draws.

What is timed: ``clear + draw + ctx.finish()``. Buffer upload and vertex-array setup are timed
separately (``upload_s``); context creation and shader compilation too (``startup_s``).

llvmpipe's thread count is ``LP_NUM_THREADS`` (default: the number of CPUs). The environment
must be set before the context exists, so :func:`configure_environment` runs first.

Optional: moderngl is imported only when a context is made. Run it alone as a smoke test:
``python -m softrice.tools.llvmpipe`` prints the renderer string. ``benchmarks/raster.py`` and
``softrice tradeoff`` (the raster family) use it when moderngl and EGL are present.
"""

from __future__ import annotations

import os
import time

import numpy as np

VERTEX_SHADER = """
#version 330
in vec4 in_clip;
void main() { gl_Position = in_clip; }
"""

FRAGMENT_SHADER = """
#version 330
void main() { }
"""

ID_FRAGMENT_SHADER = """
#version 330
out int primitive;
void main() { primitive = gl_PrimitiveID; }
"""


def configure_environment(threads: int | None = None) -> None:
    """Ask Mesa for the llvmpipe software driver (and ``threads`` rasterizer threads)."""
    os.environ["LIBGL_ALWAYS_SOFTWARE"] = "1"
    os.environ["GALLIUM_DRIVER"] = "llvmpipe"
    if threads is not None:
        os.environ["LP_NUM_THREADS"] = str(threads)


class LlvmpipeDepth:
    """A standalone llvmpipe context with a ``width`` x ``height`` depth framebuffer (and,
    with ``ids=True``, an R32I colour texture receiving ``gl_PrimitiveID``)."""

    def __init__(self, width: int, height: int, threads: int | None = None, ids: bool = False):
        configure_environment(threads)
        import moderngl

        t0 = time.perf_counter()
        self.mgl = moderngl
        self.ctx = moderngl.create_standalone_context(backend="egl", require=330)
        self.renderer = self.ctx.info["GL_RENDERER"]
        self.version = self.ctx.info["GL_VERSION"]
        if "llvmpipe" not in self.renderer.lower():
            raise RuntimeError(f"expected Mesa llvmpipe, got renderer {self.renderer!r}")
        self.width, self.height = width, height
        self.ids = ids
        self.depth = self.ctx.depth_texture((width, height))
        colour = [self.ctx.texture((width, height), 1, dtype="i4")] if ids else []
        self.fbo = self.ctx.framebuffer(color_attachments=colour, depth_attachment=self.depth)
        self.program = self.ctx.program(
            vertex_shader=VERTEX_SHADER,
            fragment_shader=ID_FRAGMENT_SHADER if ids else FRAGMENT_SHADER,
        )
        self.ctx.enable(moderngl.DEPTH_TEST)
        self.ctx.disable(moderngl.CULL_FACE)
        self.ctx.depth_func = "<"
        self.fbo.use()
        self.fbo.viewport = (0, 0, width, height)
        self.vao = None
        self.startup_s = time.perf_counter() - t0

    def upload(self, clip: np.ndarray, faces: np.ndarray) -> float:
        """Upload positions and indices and build the vertex array; returns seconds taken."""
        t0 = time.perf_counter()
        self.vbo = self.ctx.buffer(np.ascontiguousarray(clip, dtype="f4").tobytes())
        self.ibo = self.ctx.buffer(np.ascontiguousarray(faces, dtype="u4").tobytes())
        self.vao = self.ctx.vertex_array(
            self.program,
            [(self.vbo, "4f", "in_clip")],
            index_buffer=self.ibo,
            index_element_size=4,
        )
        self.ctx.finish()
        return time.perf_counter() - t0

    def draw(self) -> None:
        """Clear depth to 1.0 (and the ids), draw every triangle and wait for llvmpipe."""
        self.fbo.clear(red=-1.0, depth=1.0)  # an integer target gets the bits of -1.0f
        self.vao.render(self.mgl.TRIANGLES)
        self.ctx.finish()

    def read_depth(self) -> np.ndarray:
        """The depth buffer as (H, W) float32, row 0 at the top (GL's row 0 is the bottom)."""
        raw = self.fbo.read(attachment=-1, components=1, dtype="f4")
        return np.frombuffer(raw, dtype=np.float32).reshape(self.height, self.width)[::-1].copy()

    def read_ids(self) -> np.ndarray:
        """The primitive ids as (H, W) int32, row 0 at the top (only with ``ids=True``);
        pixels no triangle covers hold the clear value, so mask them with the depth."""
        raw = self.fbo.read(attachment=0, components=1, dtype="i4")
        return np.frombuffer(raw, dtype=np.int32).reshape(self.height, self.width)[::-1].copy()

    def release(self) -> None:
        self.ctx.release()


def main() -> None:
    configure_environment()
    gl = LlvmpipeDepth(64, 64)
    threads = os.environ.get("LP_NUM_THREADS", f"default ({os.cpu_count()} CPUs)")
    print(f"{gl.renderer} | OpenGL {gl.version} | LP_NUM_THREADS={threads}")
    clip = np.array([[-1, -1, 0, 1], [1, -1, 0, 1], [0, 1, 0, 1]], dtype=np.float64)
    gl.upload(clip, np.array([[0, 1, 2]]))
    gl.draw()
    covered = int((gl.read_depth() < 1.0).sum())
    print(f"one triangle covers {covered} of {64 * 64} pixels at depth 0.5")
    gl.release()


if __name__ == "__main__":
    main()
