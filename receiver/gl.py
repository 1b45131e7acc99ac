"""The GL renderer: ten parameters + an art set -> one RGBA frame, on the GPU or llvmpipe.

This is the only module of the project that imports moderngl. It draws exactly what
``receiver.reference.render_reference(..., method="tables")`` computes (its docstring
has the conventions stage by stage), with GL doing the arithmetic:

1. Every drawing is premultiplied once (``reference.premultiply``) and uploaded once, at
   construction: per part one RGBA8 texture array (one layer per drawing, GL_LINEAR,
   CLAMP_TO_EDGE), one RGBA8 texture per head (GL_NEAREST: it is copied 1:1), and a
   background image if one is given. Nothing but a few kilobytes of vertex data and
   uniforms goes to GL per frame.
2. A part is the quad mesh of ``receiver.warp.WarpTables`` drawn as triangle strips (one
   strip per mesh row, primitive restart between rows; each cell split along its
   top-left -> bottom-right diagonal, like ``WarpTables.triangles()`` and
   ``warp.mesh_field``). Vertex positions are the table's grid (a static buffer);
   per vertex three source positions, ``grid + tables.texcoord_offsets(i, others)`` for
   the blend's three drawings (the paper's fast path), are the only per-frame upload
   (33 x 33 x 6 floats = 26 kB per part). The fragment shader sums the three
   premultiplied bilinear samples with the blend weights; blending
   (ONE, ONE_MINUS_SRC_ALPHA) puts the part "over" the transparent canvas in its region
   (the viewport).
3. The head ``heads[frame_index % len(heads)]`` goes "over" the canvas (same blending).
4. The output framebuffer is cleared to the background colour (or gets the background
   image, stretched to the output), and the canvas is drawn over it as one quad placed
   by ``reference.canvas_to_output`` (scale to fit, rotation about the pupil midpoint,
   translation by the pupil offset), sampled GL_LINEAR / CLAMP_TO_EDGE. The quad is one
   canvas pixel larger all round and the fragment shader drops every pixel whose centre
   maps outside the canvas (0 <= x < w, 0 <= y < h, the reference's rule), so the face's
   outline does not depend on the rasteriser's sub-pixel snapping (on llvmpipe a centre
   0.001 px outside the edge is taken in: an occasional outline pixel off by a full step).
5. ``glReadPixels`` of the RGBA8 output into a numpy array (``out=`` reuses one).

No image is ever flipped: image row 0 is framebuffer row 0 (clip y = 2 y / H - 1), so
the readback comes top row first, like every array in the project.

Differences from the reference, all below a level or two: the canvas is an RGBA8
framebuffer (the reference keeps float32), and the GPU/llvmpipe filters with limited
sub-texel precision (8 bits on llvmpipe). ``tests/receiver/test_gl.py`` holds the
measured bounds (mean absolute difference per channel <= 2 and a maximum).

Cost (llvmpipe, 2 cores, 640x480, a bundled 512x512 set; ``inkface bench render``
measures it): ~5 ms a frame on a quiet machine. Per pass, alone with ``glFinish``: each
part ~1 ms (about 0.6 ms of it is setting up the mesh's 2 x 32 x 32 small triangles, the
rest the three bilinear samples per pixel), the head ~1.1 ms (512 x 512 blended), the
output ~1.1 ms (clear + the rotated canvas, bilinear, blended), the readback ~0.1 ms
(1.2 MB); numpy (mappings, 6 x 33 x 33 source positions) ~0.25 ms; the vertex upload
~0.02 ms (2 x 26 kB). Textures stay resident; no GL object is made per frame.

Determinism: the same parameters and frame index give bit-identical frames on the same
machine (no time, no randomness, no state carried between frames).

Threads: a moderngl context is current on the thread that made it; call ``render`` from
that thread.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from importlib import resources
from typing import Any

import moderngl
import numpy as np
import numpy.typing as npt

from inkface.protocol import NEUTRAL, PARAM_COUNT, InkfaceError
from inkface.receiver.artset import ArtSet, Part, RenderLimits
from inkface.receiver.expressive import ExpressiveEffect, expressive_effect
from inkface.receiver.mapping import PartMapping
from inkface.receiver.reference import FollowHead, canvas_to_output, premultiply
from inkface.receiver.warp import WarpTables

__all__ = [
    "GridFace",
    "GridRenderer",
    "Renderer",
    "RendererError",
    "create_context",
    "render_limits",
    "strip_indices",
    "triangle_indices",
]

RESTART = 0xFFFFFFFF  # moderngl enables GL_PRIMITIVE_RESTART_FIXED_INDEX: -1 as u4

Background = tuple[int, int, int] | tuple[int, int, int, int] | npt.NDArray[np.uint8]


class RendererError(InkfaceError):
    """No usable GL (no EGL, no context) or a renderer set up with impossible values."""


def create_context() -> moderngl.Context:
    """The one place the project makes a GL context: standalone, offscreen, EGL.

    Mesa's llvmpipe on a machine without a GPU (``apt-get install libegl1 libgl1``), the
    GPU's driver otherwise. RendererError with the reason if EGL can't give a context.
    """
    try:
        return moderngl.create_context(standalone=True, backend="egl", require=330)  # type: ignore[arg-type]
    except Exception as error:  # noqa: BLE001 - glcontext raises plain Exceptions
        reason = " ".join(str(error).split()) or type(error).__name__
        raise RendererError(
            f"cannot create an OpenGL 3.3 context through EGL ({reason}); "
            "install Mesa's EGL (apt-get install libegl1 libgl1) or a GPU driver"
        ) from error


def render_limits(ctx: moderngl.Context) -> RenderLimits:
    """What this context can draw (GL_MAX_TEXTURE_SIZE, GL_MAX_RENDERBUFFER_SIZE,
    GL_MAX_VIEWPORT_DIMS, GL_MAX_ARRAY_TEXTURE_LAYERS): art sets are validated against it
    (``artset.validate_artset(path, render_limits(ctx))``); llvmpipe says 16384 per side."""
    info = ctx.info
    texture, renderbuffer = int(info["GL_MAX_TEXTURE_SIZE"]), int(info["GL_MAX_RENDERBUFFER_SIZE"])
    viewport = tuple(int(v) for v in info["GL_MAX_VIEWPORT_DIMS"])
    return RenderLimits(
        texture,
        renderbuffer,
        (viewport[0], viewport[1]),
        int(info["GL_MAX_ARRAY_TEXTURE_LAYERS"]),
        f"GL_MAX_TEXTURE_SIZE {texture}, GL_MAX_RENDERBUFFER_SIZE {renderbuffer}, "
        f"GL_MAX_VIEWPORT_DIMS {viewport[0]}x{viewport[1]} of {info['GL_RENDERER']}",
    )


def _check_output_size(ctx: moderngl.Context, width: int, height: int) -> None:
    """RendererError (one line) for an output this context cannot hold in a framebuffer,
    before a GL object is made (instead of moderngl's "framebuffer is not complete")."""
    limits = render_limits(ctx)
    side = min(limits.max_renderbuffer_size, limits.max_texture_size, *limits.max_viewport)
    if width > side or height > side:
        raise RendererError(
            f"output size {width}x{height} is larger than this GL can draw: at most {side} "
            f"pixels a side ({limits.source})"
        )


def _shader(name: str) -> str:
    return resources.files("inkface.receiver").joinpath("shaders", name).read_text(encoding="utf-8")


def strip_indices(rows: int, cols: int) -> npt.NDArray[np.uint32]:
    """Index buffer drawing an (rows x cols)-cell mesh as one triangle strip per row.

    Vertex [r, c] is r * (cols + 1) + c. Row r's strip goes bottom, top, bottom, top:
    [r+1, 0], [r, 0], [r+1, 1], [r, 1], ... so every cell is split along its top-left ->
    bottom-right diagonal (the triangles of ``WarpTables.triangles()``); rows are
    separated by the primitive-restart index.
    """
    c = np.arange(cols + 1, dtype=np.uint32)
    strips = []
    for r in range(rows):
        pair = np.stack([(r + 1) * (cols + 1) + c, r * (cols + 1) + c], axis=1).ravel()
        strips.append(pair)
        if r != rows - 1:
            strips.append(np.array([RESTART], dtype=np.uint32))
    return np.concatenate(strips).astype(np.uint32)


def triangle_indices(rows: int, cols: int) -> npt.NDArray[np.uint32]:
    """Index buffer drawing an (rows x cols)-cell mesh as a list of triangles, two per
    cell split along its top-left -> bottom-right diagonal (the triangles of
    ``strip_indices`` without primitive restarts, which llvmpipe pays for per strip)."""
    r, c = np.meshgrid(np.arange(rows), np.arange(cols), indexing="ij")
    top_left = (r * (cols + 1) + c).ravel()
    top_right, bottom_left = top_left + 1, top_left + cols + 1
    bottom_right = bottom_left + 1
    cells = np.stack(
        [bottom_left, top_left, bottom_right, top_left, bottom_right, top_right], axis=1
    )
    return cells.ravel().astype(np.uint32)


class _PartGL:
    """The GL objects and per-frame scratch of one part."""

    def __init__(
        self,
        ctx: moderngl.Context,
        program: moderngl.Program,
        part: Part,
        mapping: PartMapping,
        tables: WarpTables,
        scale: float = 1.0,
    ) -> None:
        self.part = part
        self.mapping = mapping
        self.tables = tables
        self.axes = list(part.parameter_indices)
        width, height = part.size
        self.size = (width, height)
        region = part.region
        x, y, w, h = (round(v * scale) for v in (region.x, region.y, width, height))
        self.viewport: tuple[int, int, int, int] = (x, y, w, h)
        layers = np.stack([premultiply(d.image) for d in part.drawings])
        self.texture = ctx.texture_array((width, height, len(part.drawings)), 4, layers.tobytes())
        self.texture.filter = (moderngl.LINEAR, moderngl.LINEAR)
        self.texture.repeat_x = False  # CLAMP_TO_EDGE
        self.texture.repeat_y = False
        grid = np.ascontiguousarray(tables.grid, dtype=np.float32)
        self.grid = grid
        rows, cols = grid.shape[0] - 1, grid.shape[1] - 1
        self.positions = ctx.buffer(grid.tobytes())
        self.sources = np.empty((rows + 1, cols + 1, 3, 2), dtype=np.float32)
        self.sources[:] = grid[:, :, None, :]
        self.source_buffer = ctx.buffer(self.sources.tobytes(), dynamic=True)
        self.indices = ctx.buffer(strip_indices(rows, cols).tobytes())
        self.vao = ctx.vertex_array(
            program,
            [
                (self.positions, "2f", "position"),
                (self.source_buffer, "2f 2f 2f", "source0", "source1", "source2"),
            ],
            index_buffer=self.indices,
            index_element_size=4,
        )
        self.layers = (0.0, 0.0, 0.0)
        self.weights = (1.0, 0.0, 0.0)

    def prepare(self, values: npt.NDArray[np.float64]) -> None:
        """CPU side of a frame: the blend, and the three drawings' source positions."""
        blend = self.mapping.blend(values[self.axes])
        indices = [int(i) for i in blend.indices]
        weights = [float(w) for w in blend.weights]
        for k in range(3):
            if weights[k] > 0.0:
                offsets = self.tables.texcoord_offsets(indices[k], blend.others(k))
                np.add(self.grid, offsets, out=self.sources[:, :, k, :])
            else:
                self.sources[:, :, k, :] = self.grid  # not sampled in effect (weight 0)
        self.layers = (float(indices[0]), float(indices[1]), float(indices[2]))
        self.weights = (weights[0], weights[1], weights[2])

    def upload(self) -> None:
        self.source_buffer.write(self.sources)

    def release(self) -> None:
        for obj in (self.vao, self.source_buffer, self.positions, self.indices, self.texture):
            obj.release()


class Renderer:
    """Renders frames of one art set at one output size with a context it is given.

    ctx: a moderngl context (``create_context()``; tests use the ``gl_context`` fixture).
    size: (width, height) of the output.
    background: an RGB or RGBA colour (0..255, straight alpha), or an (h, w, 3|4) uint8
        image, stretched to the output (bilinear).
    training: optional per-part training points replacing the art set's defaults,
        ``{"eyes": (D_eyes, 4), "mouths": (D_mouths, 3)}`` in physical units (a user's
        training profile, issue 9); a part not named keeps its own mapping.
    grid, alphas, cache: passed to ``WarpTables.build`` (the defaults are the reference's).
    canvas_scale: the canvas (parts and head) is drawn at this fraction of the art set's
        resolution (0 < s <= 1; 1 = the reference). The live receiver's cheapest level
        uses 0.5 together with a smaller output: a quarter of the pixels in every pass.
    follow_head: how the head follows the pupils' position ("on", "off", "clamp":
        ``receiver.reference.FOLLOW_HEAD_MODES``).
    expressive: jitter and redden the face at strongly raised brows
        (``receiver.expressive``, as ``render_reference``).

    Every GL object is made here; ``render`` makes none. ``release()`` frees them
    (idempotent); the context itself belongs to the caller.
    """

    def __init__(
        self,
        ctx: moderngl.Context,
        artset: ArtSet,
        size: tuple[int, int] = (640, 480),
        background: Background = (255, 255, 255, 255),
        *,
        training: Mapping[str, npt.ArrayLike] | None = None,
        grid: tuple[int, int] = (32, 32),
        alphas: int = 17,
        cache: bool | str = True,
        canvas_scale: float = 1.0,
        follow_head: FollowHead = "on",
        expressive: bool = False,
    ) -> None:
        width, height = int(size[0]), int(size[1])
        self.follow_head: FollowHead = follow_head
        self.expressive = expressive
        if not 0.0 < canvas_scale <= 1.0:
            raise RendererError(f"canvas scale {canvas_scale!r} must be in (0, 1]")
        self.canvas_scale = float(canvas_scale)
        if not (1 <= width <= 16384 and 1 <= height <= 16384):
            raise RendererError(f"output size {width}x{height} is out of range (1..16384 per side)")
        _check_output_size(ctx, width, height)
        self.ctx = ctx
        self.artset = artset
        self.size = (width, height)
        self._released = False
        self._objects: list[Any] = []
        self._bg_colour, self._bg_image = _background(background)
        training = artset.training_by_part(training or {})
        unknown = set(training) - {p.name for p in artset.parts}
        if unknown:
            have = ", ".join(p.name for p in artset.parts)
            raise RendererError(
                f"training points for unknown part(s) {sorted(unknown)}; the parts are {have}"
            )
        try:
            self._setup(grid, alphas, cache, training or {})
        except BaseException:
            self.release()
            raise

    # -- construction ------------------------------------------------------------------
    def _keep(self, obj: Any) -> Any:
        self._objects.append(obj)
        return obj

    def _setup(
        self,
        grid: tuple[int, int],
        alphas: int,
        cache: bool | str,
        training: Mapping[str, npt.ArrayLike],
    ) -> None:
        ctx = self.ctx
        artset = self.artset
        self._part_program = self._keep(
            ctx.program(vertex_shader=_shader("part.vert"), fragment_shader=_shader("part.frag"))
        )
        self._part_program["drawings"] = 0
        self._quad_program = self._keep(
            ctx.program(vertex_shader=_shader("quad.vert"), fragment_shader=_shader("quad.frag"))
        )
        self._quad_program["image"] = 0
        self._parts: list[_PartGL] = []
        for part in artset.parts:
            if part.name in training:
                points = np.asarray(training[part.name], dtype=np.float64)
                expected = (len(part.drawings), part.training_points.shape[1])
                if points.shape != expected:
                    raise RendererError(
                        f"training points for {part.name} have shape {points.shape}, "
                        f"expected {expected}"
                    )
                mapping = PartMapping(points, tuple(d.name for d in part.drawings))
            else:
                mapping = part.mapping
            tables = WarpTables.build(part, grid=grid, alphas=alphas, cache=cache)
            part_gl = _PartGL(ctx, self._part_program, part, mapping, tables, self.canvas_scale)
            self._parts.append(part_gl)
            self._objects.append(part_gl)

        canvas_w, canvas_h = artset.meta.canvas
        self._canvas_size = (canvas_w, canvas_h)
        self._heads = []
        for head in artset.heads:
            texture = self._keep(
                ctx.texture((canvas_w, canvas_h), 4, premultiply(head.image).tobytes())
            )
            scaled = self.canvas_scale < 1.0
            texture.filter = (
                (moderngl.LINEAR, moderngl.LINEAR)
                if scaled
                else (
                    moderngl.NEAREST,
                    moderngl.NEAREST,
                )
            )
            texture.repeat_x = False
            texture.repeat_y = False
            self._heads.append(texture)
        self._canvas_pixels = (
            max(1, round(canvas_w * self.canvas_scale)),
            max(1, round(canvas_h * self.canvas_scale)),
        )
        self._canvas = self._keep(ctx.texture(self._canvas_pixels, 4))
        self._canvas.filter = (moderngl.LINEAR, moderngl.LINEAR)
        self._canvas.repeat_x = False
        self._canvas.repeat_y = False
        self._canvas_fbo = self._keep(ctx.framebuffer(color_attachments=[self._canvas]))

        width, height = self.size
        self._output = self._keep(ctx.renderbuffer((width, height), 4))
        self._output_fbo = self._keep(ctx.framebuffer(color_attachments=[self._output]))
        corners = np.array([0, 0, 1, 0, 0, 1, 1, 1], dtype=np.float32)
        self._corners = self._keep(ctx.buffer(corners.tobytes()))
        self._quad = self._keep(
            ctx.vertex_array(self._quad_program, [(self._corners, "2f", "corner")])
        )
        self._background_texture = None
        if self._bg_image is not None:
            image = self._bg_image
            texture = self._keep(ctx.texture((image.shape[1], image.shape[0]), 4, image.tobytes()))
            texture.filter = (moderngl.LINEAR, moderngl.LINEAR)
            texture.repeat_x = False
            texture.repeat_y = False
            self._background_texture = texture
        self._identity_canvas = _mat3x2(np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]))
        if self._background_texture is not None:
            bw, bh = self._background_texture.size
            self._stretch_background = _mat3x2(
                np.array([[width / bw, 0.0, 0.0], [0.0, height / bh, 0.0]])
            )
        if self._bg_image is None:
            self._opaque = self._bg_colour[3] >= 1.0
        else:
            self._opaque = bool((self._bg_image[..., 3] == 255).all())
        self._scratch: npt.NDArray[np.uint8] | None = None

    # -- frames ------------------------------------------------------------------------
    @property
    def heads(self) -> int:
        return len(self._heads)

    def render(
        self,
        params: npt.ArrayLike,
        frame_index: int = 0,
        out: npt.NDArray[np.uint8] | None = None,
        timings: dict[str, float] | None = None,
    ) -> npt.NDArray[np.uint8]:
        """(H, W, 4) uint8 RGBA, straight alpha, rows top first: the frame for ``params``.

        params: (10,) physical parameters (NaN entries -> neutral, like the reference).
        frame_index: picks the head, ``heads[frame_index % len(heads)]`` (shimmer).
        out: an (H, W, 4) uint8 C-contiguous array to read the frame into (no allocation);
            by default a new array.
        timings: if a dict, the frame is rendered in stages with ``glFinish`` between them
            and the milliseconds of each are added to it: "cpu" (mappings and mesh source
            positions in numpy), "upload" (vertex buffers), "draw" (all passes),
            "readback" (``glReadPixels``). The stalls make the sum a bit larger than a
            pipelined frame; only benchmarks use it.
        """
        if self._released:
            raise RendererError("render() after release()")
        values = np.asarray(params, dtype=np.float64)
        if values.shape != (PARAM_COUNT,):
            raise ValueError(f"parameters have shape {values.shape}, expected ({PARAM_COUNT},)")
        values = np.where(np.isfinite(values), values, NEUTRAL)
        width, height = self.size
        if out is None:
            out = np.empty((height, width, 4), dtype=np.uint8)
        elif out.shape != (height, width, 4) or out.dtype != np.uint8 or not out.flags.c_contiguous:
            raise ValueError(f"out must be a C-contiguous ({height}, {width}, 4) uint8 array")
        ctx = self.ctx
        clock = time.perf_counter
        t0 = clock()
        for part in self._parts:
            part.prepare(values)
        matrix = canvas_to_output(self.artset, values, self.size, self.follow_head)
        effect = ExpressiveEffect(0.0)
        if self.expressive:
            effect = expressive_effect(values, frame_index, self.size)
            matrix = effect.jitter(matrix, self.size)
        t1 = clock()
        for part in self._parts:
            part.upload()
        if timings is not None:
            ctx.finish()
        t2 = clock()
        self._draw(matrix, frame_index, effect.red_factors())
        if timings is not None:
            ctx.finish()
        t3 = clock()
        self._output_fbo.read_into(out, components=4, alignment=1)
        t4 = clock()
        if not self._opaque:
            _unpremultiply(out)
        if timings is not None:
            for key, value in (
                ("cpu", t1 - t0),
                ("upload", t2 - t1),
                ("draw", t3 - t2),
                ("readback", t4 - t3),
            ):
                timings[key] = timings.get(key, 0.0) + value * 1000.0
        return out

    def _draw(
        self, matrix: npt.NDArray[np.float64], frame_index: int, red: tuple[float, float]
    ) -> None:
        ctx = self.ctx
        ctx.disable(moderngl.DEPTH_TEST | moderngl.CULL_FACE)
        ctx.enable(moderngl.BLEND)
        ctx.blend_func = moderngl.ONE, moderngl.ONE_MINUS_SRC_ALPHA
        ctx.blend_equation = (moderngl.FUNC_ADD, moderngl.FUNC_ADD)

        # The canvas: transparent, the parts over it in their regions, the head over all.
        self._canvas_fbo.use()
        self._canvas_fbo.clear(0.0, 0.0, 0.0, 0.0)
        program = self._part_program
        for part in self._parts:
            ctx.viewport = part.viewport
            program["part_size"] = part.size
            program["layers"] = part.layers
            program["weights"] = part.weights
            part.texture.use(0)
            part.vao.render(moderngl.TRIANGLE_STRIP)
        ctx.viewport = (0, 0, *self._canvas_pixels)
        quad = self._quad_program
        quad["source_size"] = self._canvas_size
        quad["target_size"] = self._canvas_size
        quad["transform"] = self._identity_canvas
        quad["margin"] = 0.0
        quad["clip"] = False
        quad["red"] = (0.0, 0.0)
        self._heads[frame_index % len(self._heads)].use(0)
        self._quad.render(moderngl.TRIANGLE_STRIP)

        # The output: the background, then the canvas over it, placed by the face pose.
        self._output_fbo.use()
        width, height = self.size
        ctx.viewport = (0, 0, width, height)
        r, g, b, a = self._bg_colour
        self._output_fbo.clear(r * a, g * a, b * a, a)
        quad["target_size"] = self.size
        if self._background_texture is not None:
            ctx.disable(moderngl.BLEND)
            quad["source_size"] = self._background_texture.size
            quad["transform"] = self._stretch_background
            self._background_texture.use(0)
            self._quad.render(moderngl.TRIANGLE_STRIP)
            ctx.enable(moderngl.BLEND)
            quad["source_size"] = self._canvas_size
        # One canvas pixel of margin, and the shader keeps exactly the pixels whose
        # centre maps onto the canvas (the reference's rule; float32 precision).
        quad["transform"] = _mat3x2(matrix)
        quad["margin"] = 1.0
        quad["clip"] = True
        quad["red"] = red
        self._canvas.use(0)
        self._quad.render(moderngl.TRIANGLE_STRIP)
        ctx.disable(moderngl.BLEND)  # leave the shared context in its default state

    # -- lifetime ----------------------------------------------------------------------
    def release(self) -> None:
        """Free every GL object this renderer made (idempotent; the context stays)."""
        if self._released:
            return
        self._released = True
        mine = [getattr(self, name, None) for name in ("_canvas_fbo", "_output_fbo")]
        if any(fbo is not None and self.ctx.fbo is fbo for fbo in mine):
            # Deleting the bound framebuffer leaves a dead name bound; moderngl would
            # rebind it (GL_INVALID_OPERATION) when the next framebuffer is made.
            self.ctx.detect_framebuffer(0).use()
        for obj in reversed(self._objects):
            with contextlib.suppress(Exception):  # releasing what is left anyway
                obj.release()
        self._objects.clear()

    def __enter__(self) -> Renderer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()


@dataclass(frozen=True, slots=True)
class GridFace:
    """One face of a ``GridRenderer`` frame."""

    artset: str
    """The name it was added under (``GridRenderer.add_artset``)."""
    params: npt.NDArray[np.float64]
    """(10,) physical parameters (NaN entries -> neutral)."""
    cell: tuple[int, int, int, int]
    """(x, y, w, h) output pixels the face is fitted into (as ``canvas_to_output`` fits a
    face into a whole output), and clipped to."""
    label: npt.NDArray[np.uint8] | None = None
    """An (h, w) coverage mask (0..255) drawn in ``label_colour`` centred under the cell."""


GRID_MESH_LEVELS = (8, 16, 32)
"""Warp mesh densities (cells per side) a grid part is drawn with: the least one whose
cells come out at most ``GRID_MESH_CELL_PX`` output pixels wide. On llvmpipe a part
costs about its triangle count (several microseconds each), not its pixels: 8 faces at
1280x720 show the ink eyes 143 pixels wide, an 8 x 8 mesh there (18-pixel cells) instead
of the reference's 32 x 32 draws 16 times fewer triangles; a face alone in 1280x720
(eyes 305 pixels wide) gets 16 x 16, one magnified more gets 32 x 32."""
GRID_MESH_CELL_PX = 20.0
_PART_FLOATS = 18  # position 2, uv0..2 6, layers 3, weights 3, cell 4
_HEAD_FLOATS = 10  # position 2, source 2, cell 4, band 2
_QUAD = np.array([[0, 0], [1, 0], [0, 1], [0, 1], [1, 0], [1, 1]], dtype=np.float64)
HEAD_BAND_PX = 32
"""Heads are drawn as bands of this many canvas rows, each only as wide as what any head
drawing has there (about half the canvas is transparent: those pixels cost nothing)."""
_MIP_MARGIN_PX = 8  # what a coarser mip level's filter reaches beyond the drawn pixels


def head_bands(artset: ArtSet) -> npt.NDArray[np.float64]:
    """(B, 4) x0, y0, x1, y1 canvas pixels: bands of ``HEAD_BAND_PX`` rows holding every
    non-transparent pixel of every head drawing (x grown by ``_MIP_MARGIN_PX``, the outer
    edges by one pixel more for the canvas clip rule); empty bands left out."""
    width, height = artset.meta.canvas
    seen = np.zeros((height, width), dtype=bool)
    for head in artset.heads:
        seen |= head.image[..., 3] > 0
    bands = []
    for y0 in range(0, height, HEAD_BAND_PX):
        y1 = min(height, y0 + HEAD_BAND_PX)
        columns = np.flatnonzero(seen[y0:y1].any(axis=0))
        if len(columns) == 0:
            continue
        x0 = max(-1.0, float(columns[0]) - _MIP_MARGIN_PX)
        x1 = min(width + 1.0, float(columns[-1]) + 1 + _MIP_MARGIN_PX)
        bands.append((x0, float(y0), x1, float(y1)))
    return np.array(bands, dtype=np.float64).reshape(-1, 4)


class _GridMesh:
    """A part's warp mesh at one density: its tables, vertex grid, and an index buffer
    drawing ``slots`` faces' meshes (one after another in the vertex buffer) in one call."""

    def __init__(self, ctx: moderngl.Context, tables: WarpTables, slots: int) -> None:
        self.tables = tables
        self.grid = np.ascontiguousarray(tables.grid, dtype=np.float64)
        rows, cols = self.grid.shape[0] - 1, self.grid.shape[1] - 1
        self.vertices = (rows + 1) * (cols + 1)
        one = triangle_indices(rows, cols)
        every = one[None, :] + (np.arange(slots, dtype=np.uint32) * self.vertices)[:, None]
        self.indices = ctx.buffer(every.astype(np.uint32).tobytes())
        self.per_face = len(one)


class _GridPart:
    """One part of an art set in the grid: its drawings (one mipmapped texture array), its
    meshes by density, and one vertex buffer holding every face's mesh of a frame."""

    def __init__(
        self,
        ctx: moderngl.Context,
        program: moderngl.Program,
        part: Part,
        levels: Sequence[int],
        slots: int,
        cache: bool | str,
    ) -> None:
        self.part, self.mapping, self.axes = part, part.mapping, list(part.parameter_indices)
        self.size = part.size
        self.origin = np.array([part.region.x, part.region.y], dtype=np.float64)
        layers = np.stack([premultiply(d.image) for d in part.drawings])
        self.texture = ctx.texture_array((*part.size, len(part.drawings)), 4, layers.tobytes())
        _mipmapped(self.texture)
        self.meshes = {
            n: _GridMesh(ctx, WarpTables.build(part, grid=(n, n), cache=cache), slots)
            for n in levels
        }
        most = max(m.vertices for m in self.meshes.values())
        self.data = np.zeros((slots * most, _PART_FLOATS), dtype=np.float32)
        self.buffer = ctx.buffer(reserve=self.data.nbytes, dynamic=True)
        layout = "2f 2f 2f 2f 3f 3f 4f"
        names = ("position", "uv0", "uv1", "uv2", "layers", "weights", "cell")
        self.vaos = {
            n: ctx.vertex_array(
                program,
                [(self.buffer, layout, *names)],
                index_buffer=m.indices,
                index_element_size=4,
            )
            for n, m in self.meshes.items()
        }

    def level(self, scale: float) -> int:
        """The mesh density for a part shown at ``scale`` output pixels per art pixel."""
        shown = max(self.size) * scale
        fitting = [n for n in self.meshes if shown / n <= GRID_MESH_CELL_PX]
        return min(fitting) if fitting else max(self.meshes)

    def fill(self, row: int, mesh: _GridMesh, placed: _Placed) -> None:
        """Face ``placed``'s vertices into ``data[row : row + mesh.vertices]``."""
        blend = self.mapping.blend(placed.values[self.axes])
        indices = [int(i) for i in blend.indices]
        weights = [float(w) for w in blend.weights]
        block = self.data[row : row + mesh.vertices]
        grid = mesh.grid.reshape(-1, 2)
        canvas = grid + self.origin
        block[:, 0:2] = canvas @ placed.matrix[:, :2].T + placed.matrix[:, 2]
        size = np.array(self.size, dtype=np.float64)
        for k in range(3):
            if weights[k] > 0.0:
                offsets = mesh.tables.texcoord_offsets(indices[k], blend.others(k))
                block[:, 2 + 2 * k : 4 + 2 * k] = (grid + offsets.reshape(-1, 2)) / size
            else:
                block[:, 2 + 2 * k : 4 + 2 * k] = grid / size  # weight 0: not seen
        block[:, 8:11] = indices
        block[:, 11:14] = weights
        block[:, 14:18] = placed.clip

    def release(self) -> None:
        for vao in self.vaos.values():
            vao.release()
        for mesh in self.meshes.values():
            mesh.indices.release()
        self.buffer.release()
        self.texture.release()


@dataclass(frozen=True, slots=True)
class _Placed:
    """A face of a frame, placed: its parameters, canvas -> output matrix, clip rect."""

    face: GridFace
    values: npt.NDArray[np.float64]
    matrix: npt.NDArray[np.float64]
    """(2, 3) art-set canvas pixels -> output pixels (the cell's origin included)."""
    clip: tuple[float, float, float, float]
    """x0, y0, x1, y1: output pixels whose centre lies inside are drawn."""
    scale: float


class _GridSet:
    """An art set's GL objects in the grid: one texture set (parts, heads), its meshes,
    and the vertex buffers every face drawn in it shares."""

    def __init__(
        self,
        ctx: moderngl.Context,
        programs: tuple[moderngl.Program, moderngl.Program],
        artset: ArtSet,
        slots: int,
        levels: Sequence[int],
        cache: bool | str,
    ) -> None:
        part_program, head_program = programs
        self.head_program = head_program
        self.artset = artset
        self.canvas = artset.meta.canvas
        self.objects: list[Any] = []
        self.parts: list[_GridPart] = []
        self.heads: list[Any] = []
        try:
            for part in artset.parts:
                self.parts.append(_GridPart(ctx, part_program, part, levels, slots, cache))
            for head in artset.heads:
                texture = ctx.texture(self.canvas, 4, premultiply(head.image).tobytes())
                _mipmapped(texture)
                self.heads.append(texture)
            bands = head_bands(artset)
            self.head_vertices = 6 * len(bands)
            self.head_data = np.zeros((slots * self.head_vertices, _HEAD_FLOATS), np.float32)
            self.head_buffer = ctx.buffer(reserve=max(4, self.head_data.nbytes), dynamic=True)
            self.objects.append(self.head_buffer)
            layout = [(self.head_buffer, "2f 2f 4f 2f", "position", "source", "cell", "band")]
            self.head_vao = ctx.vertex_array(head_program, layout)
            self.objects.append(self.head_vao)
        except BaseException:
            self.release()
            raise
        # Each band's quad reaches one row into its neighbours (and one pixel past the
        # canvas); the shader keeps a pixel in the band whose rows [y0, y1) its centre
        # maps into, and only if it maps onto the canvas (the reference's rule, as in the
        # single-face Renderer): every pixel is drawn once, whatever the rasteriser does.
        corners, rows = [], []
        for x0, y0, x1, y1 in bands:
            low, high = (y0 - 1.0, y1 + 1.0)
            corners.append(_QUAD * (x1 - x0, high - low) + (x0, low))
            rows.append(np.tile([y0, y1], (6, 1)))
        self.head_corners = np.concatenate(corners) if corners else np.zeros((0, 2))
        self.head_rows = np.concatenate(rows) if rows else np.zeros((0, 2))

    def draw(self, ctx: moderngl.Context, placed: Sequence[_Placed], frame_index: int) -> None:
        """Every face of this set: one draw per part, one for all heads."""
        count = len(placed)
        scale = max(p.scale for p in placed)
        for part in self.parts:
            level = part.level(scale)
            mesh = part.meshes[level]
            for slot, item in enumerate(placed):
                part.fill(slot * mesh.vertices, mesh, item)
            part.buffer.write(part.data[: count * mesh.vertices])
            part.texture.use(0)
            part.vaos[level].render(moderngl.TRIANGLES, vertices=count * mesh.per_face)
        corners, per_face = self.head_corners, self.head_vertices
        if per_face == 0:
            return
        for slot, item in enumerate(placed):
            block = self.head_data[slot * per_face : (slot + 1) * per_face]
            block[:, 0:2] = corners @ item.matrix[:, :2].T + item.matrix[:, 2]
            block[:, 2:4] = corners
            block[:, 4:8] = item.clip
            block[:, 8:10] = self.head_rows
        self.head_buffer.write(self.head_data[: count * per_face])
        self.head_program["source_size"] = self.canvas
        self.heads[frame_index % len(self.heads)].use(0)
        self.head_vao.render(moderngl.TRIANGLES, vertices=count * per_face)

    def release(self) -> None:
        for part in self.parts:
            with contextlib.suppress(Exception):
                part.release()
        for obj in (*self.heads, *reversed(self.objects)):
            with contextlib.suppress(Exception):
                obj.release()
        self.parts, self.heads, self.objects = [], [], []


def _mipmapped(texture: Any) -> None:
    """Mipmapped, CLAMP_TO_EDGE, for a drawing shown at a fraction of its size. The
    shaders sample with a LOD bias of -1 and LINEAR_MIPMAP_NEAREST: one bilinear sample of
    the full-size drawing down to 0.35 of its size, as the single-face Renderer resamples
    its canvas (trilinear's two samples cost a third of a frame on llvmpipe, and blur),
    and of a coarser level only below that, where bilinear alone would alias."""
    texture.build_mipmaps()
    texture.filter = (moderngl.LINEAR_MIPMAP_NEAREST, moderngl.LINEAR)
    texture.repeat_x = False
    texture.repeat_y = False


class GridRenderer:
    """Many faces in one output frame, each drawn at its cell's size, in a few draws.

    ctx: a moderngl context (the caller's). size: (width, height) of the output.
    max_faces: the most faces in one frame.
    background: an RGB colour, or an (h, w, 3|4) uint8 image stretched to the output.
    grid: the densest warp mesh used (cells per side; the levels of ``GRID_MESH_LEVELS``
        up to it are built, and each frame a part is drawn with the least that keeps its
        mesh cells within ``GRID_MESH_CELL_PX`` output pixels).
    follow_head: how the head follows the pupils ("on", "off", "clamp"), as ``Renderer``.

    Every art set is uploaded once (``add_artset``: one texture set, meshes and vertex
    buffers per art set, whatever number of faces use it). A frame (``render``) clears
    the output (or draws the background image), then per art set draws each part of every
    face in one call (all faces' warped meshes in one vertex buffer, each vertex placed
    straight into the output by its face's pose: ``reference.canvas_to_output`` fitted to
    the cell) and every head in one call, each face clipped to its cell in the fragment
    shader; drawings are mipmapped (trilinear). So a frame is 1 + 3 draws per art set in
    use, whatever the number of faces, and one readback. Labels are composited after
    the readback. The CPU side per face is the single-face Renderer's (blend and source
    positions) at the fitted mesh density, plus a matrix product per vertex.

    Against ``Renderer`` at a cell the size of its output, one face differs only in
    resampling (each drawing resampled once into the output instead of twice, through
    the canvas): ``tests/system/test_room_grid.py`` holds the bound.
    """

    def __init__(
        self,
        ctx: moderngl.Context,
        size: tuple[int, int],
        *,
        max_faces: int = 16,
        background: Background = (255, 255, 255),
        label_colour: tuple[int, int, int] = (40, 40, 40),
        grid: tuple[int, int] = (32, 32),
        cache: bool | str = True,
        follow_head: FollowHead = "on",
    ) -> None:
        width, height = int(size[0]), int(size[1])
        if not (1 <= width <= 16384 and 1 <= height <= 16384):
            raise RendererError(f"output size {width}x{height} is out of range (1..16384 per side)")
        if max_faces < 1:
            raise RendererError(f"max_faces is {max_faces}, it must be 1 or more")
        _check_output_size(ctx, width, height)
        self.ctx, self.size, self.max_faces = ctx, (width, height), max_faces
        self.follow_head: FollowHead = follow_head
        colour, self._bg_image = _background(background)
        r, g, b, a = colour
        self.background = (r * a, g * a, b * a, 1.0) if self._bg_image is None else (0, 0, 0, 1.0)
        self.label_colour = np.array(label_colour, dtype=np.float32)
        densest = max(1, int(grid[0]))
        self._levels = tuple(n for n in GRID_MESH_LEVELS if n < densest) + (densest,)
        self._cache = cache
        self._sets: dict[str, _GridSet] = {}
        self._objects: list[Any] = []
        self._released = False
        try:
            self._setup()
        except BaseException:
            self.release()
            raise

    def _setup(self) -> None:
        ctx = self.ctx
        keep = self._objects.append
        self._part_program = ctx.program(
            vertex_shader=_shader("grid_part.vert"), fragment_shader=_shader("grid_part.frag")
        )
        keep(self._part_program)
        self._part_program["drawings"] = 0
        self._part_program["target_size"] = self.size
        self._head_program = ctx.program(
            vertex_shader=_shader("grid_head.vert"), fragment_shader=_shader("grid_head.frag")
        )
        keep(self._head_program)
        self._head_program["image"] = 0
        self._head_program["target_size"] = self.size
        self._output = ctx.renderbuffer(self.size, 4)
        keep(self._output)
        self._output_fbo = ctx.framebuffer(color_attachments=[self._output])
        keep(self._output_fbo)
        self._background_quad: Any = None
        if self._bg_image is not None:
            self._setup_background(self._bg_image)

    def _setup_background(self, image: npt.NDArray[np.uint8]) -> None:
        ctx = self.ctx
        texture = ctx.texture((image.shape[1], image.shape[0]), 4, image.tobytes())
        self._objects.append(texture)
        texture.filter = (moderngl.LINEAR, moderngl.LINEAR)
        texture.repeat_x = texture.repeat_y = False
        program = ctx.program(
            vertex_shader=_shader("quad.vert"), fragment_shader=_shader("quad.frag")
        )
        self._objects.append(program)
        width, height = self.size
        bw, bh = texture.size
        program["image"] = 0
        program["source_size"] = (bw, bh)
        program["target_size"] = self.size
        program["transform"] = _mat3x2(np.array([[width / bw, 0.0, 0.0], [0.0, height / bh, 0.0]]))
        program["margin"] = 0.0
        program["clip"] = False
        corners = ctx.buffer(np.array([0, 0, 1, 0, 0, 1, 1, 1], dtype=np.float32).tobytes())
        self._objects.append(corners)
        self._background_quad = ctx.vertex_array(program, [(corners, "2f", "corner")])
        self._objects.append(self._background_quad)
        self._background_texture = texture

    def add_artset(self, name: str, artset: ArtSet) -> None:
        """Upload ``artset`` under ``name`` (once; a name already added is kept)."""
        if self._released:
            raise RendererError("add_artset() after release()")
        if name not in self._sets:
            programs = (self._part_program, self._head_program)
            self._sets[name] = _GridSet(
                self.ctx, programs, artset, self.max_faces, self._levels, self._cache
            )

    def has_artset(self, name: str) -> bool:
        return name in self._sets

    def render(
        self,
        faces: Sequence[GridFace],
        frame_index: int = 0,
        out: npt.NDArray[np.uint8] | None = None,
    ) -> npt.NDArray[np.uint8]:
        """(H, W, 4) uint8 RGBA (opaque), rows top first: every face in its cell.

        out: an (H, W, 4) or (H, W, 3) C-contiguous uint8 array to read the frame into; an
        RGB one gets the frame without alpha straight from GL (a sink's RGB frame, without
        numpy's strided copy of three channels out of four: 6 ms at 1280x720).
        """
        if self._released:
            raise RendererError("render() after release()")
        if len(faces) > self.max_faces:
            raise RendererError(f"{len(faces)} faces, this renderer draws {self.max_faces} at most")
        width, height = self.size
        if out is None:
            out = np.empty((height, width, 4), dtype=np.uint8)
        elif (
            out.shape not in ((height, width, 4), (height, width, 3))
            or out.dtype != np.uint8
            or not out.flags.c_contiguous
        ):
            raise ValueError(f"out must be a C-contiguous ({height}, {width}, 3|4) uint8 array")
        by_set: dict[str, list[_Placed]] = {}
        for face in faces:
            by_set.setdefault(face.artset, []).append(self._place(face))
        ctx = self.ctx
        self._output_fbo.use()
        ctx.viewport = (0, 0, width, height)
        ctx.scissor = None
        ctx.disable(moderngl.DEPTH_TEST | moderngl.CULL_FACE)
        self._output_fbo.clear(*self.background)
        if self._background_quad is not None:
            self._background_texture.use(0)
            self._background_quad.render(moderngl.TRIANGLE_STRIP)
        ctx.enable(moderngl.BLEND)
        ctx.blend_func = moderngl.ONE, moderngl.ONE_MINUS_SRC_ALPHA
        ctx.blend_equation = (moderngl.FUNC_ADD, moderngl.FUNC_ADD)
        for name, placed in by_set.items():
            self._sets[name].draw(ctx, placed, frame_index)
        ctx.disable(moderngl.BLEND)
        self._output_fbo.read_into(out, components=out.shape[2], alignment=1)
        for face in faces:
            if face.label is not None:
                self._stamp(out, face)
        return out

    def _place(self, face: GridFace) -> _Placed:
        grid_set = self._sets.get(face.artset)
        if grid_set is None:
            raise RendererError(f"art set {face.artset!r} was not added to the grid renderer")
        values = np.asarray(face.params, dtype=np.float64)
        if values.shape != (PARAM_COUNT,):
            raise ValueError(f"parameters have shape {values.shape}, expected ({PARAM_COUNT},)")
        values = np.where(np.isfinite(values), values, NEUTRAL)
        x0, y0, cell_w, cell_h = face.cell
        matrix = canvas_to_output(grid_set.artset, values, (cell_w, cell_h), self.follow_head)
        matrix = np.array(matrix[:2], dtype=np.float64)
        matrix[:, 2] += (x0, y0)
        scale = float(np.hypot(matrix[0, 0], matrix[1, 0]))
        clip = (float(x0), float(y0), float(x0 + cell_w), float(y0 + cell_h))
        return _Placed(face, values, matrix, clip, scale)

    def _stamp(self, out: npt.NDArray[np.uint8], face: GridFace) -> None:
        """The label's coverage in ``label_colour`` over the frame, under the cell."""
        assert face.label is not None
        x0, y0, cell_w, cell_h = face.cell
        mask = face.label[: max(0, self.size[1] - (y0 + cell_h)), :cell_w]
        h, w = mask.shape
        if h == 0 or w == 0:
            return
        x = x0 + (cell_w - w) // 2
        target = out[y0 + cell_h : y0 + cell_h + h, x : x + w, :3]
        alpha = mask[:, :, None].astype(np.float32) / 255.0
        target[:] = np.rint(target * (1.0 - alpha) + self.label_colour * alpha).astype(np.uint8)

    def release(self) -> None:
        """Free every GL object (idempotent; the context stays)."""
        if self._released:
            return
        self._released = True
        fbo = getattr(self, "_output_fbo", None)
        if fbo is not None and self.ctx.fbo is fbo:
            self.ctx.detect_framebuffer(0).use()
        for grid_set in self._sets.values():
            with contextlib.suppress(Exception):
                grid_set.release()
        self._sets.clear()
        for obj in reversed(self._objects):
            with contextlib.suppress(Exception):
                obj.release()
        self._objects.clear()

    def __enter__(self) -> GridRenderer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()


def _mat3x2(matrix: npt.NDArray[np.float64]) -> tuple[float, ...]:
    """A (2, 3) affine matrix as GLSL mat3x2 uniform values (column-major)."""
    return tuple(float(v) for v in np.asarray(matrix, dtype=np.float64).T.ravel())


def _background(
    background: Background,
) -> tuple[tuple[float, float, float, float], npt.NDArray[np.uint8] | None]:
    """(premultiplication-ready straight RGBA colour in 0..1, premultiplied RGBA image or None)."""
    if isinstance(background, np.ndarray):
        image = background
        if (
            image.dtype != np.uint8
            or image.ndim != 3
            or image.shape[2] not in (3, 4)
            or min(image.shape[:2]) < 1
        ):
            raise RendererError(
                f"background image must be (h, w, 3|4) uint8, got {image.dtype} {image.shape}"
            )
        if image.shape[2] == 3:
            image = np.concatenate([image, np.full(image.shape[:2] + (1,), 255, np.uint8)], axis=2)
        return (0.0, 0.0, 0.0, 0.0), np.ascontiguousarray(premultiply(image))
    values = tuple(int(v) for v in background)
    if len(values) == 3:
        values = (*values, 255)
    if len(values) != 4 or not all(0 <= v <= 255 for v in values):
        raise RendererError(f"background colour {background!r} must be 3 or 4 values in 0..255")
    r, g, b, a = (v / 255.0 for v in values)
    return (r, g, b, a), None


def _unpremultiply(frame: npt.NDArray[np.uint8]) -> None:
    """In place: premultiplied RGBA8 -> straight (only for a see-through background)."""
    alpha = frame[..., 3:4].astype(np.float32)
    rgb = frame[..., :3].astype(np.float32) * 255.0 / np.maximum(alpha, 1.0)
    frame[..., :3] = np.clip(np.rint(rgb), 0, 255).astype(np.uint8)
