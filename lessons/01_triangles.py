"""Lesson 01 -- Triangles: edge functions, the top-left rule, sub-pixel snapping, the z-buffer.

How a GPU (and ``softrice.raster``) decides which pixels a triangle covers, step by step:

1. the three edge functions of a triangle, and their AND: coverage;
2. the top-left rule: two triangles sharing an edge through pixel centres cover every pixel
   exactly once (a naive "E >= 0 on every edge" rule covers the shared edge twice);
3. sub-pixel snapping: vertices are rounded to 1/256 pixel, so coverage moves smoothly and
   exactly with the triangle;
4. watertight meshes (a fan and a jittered grid) cover every pixel exactly once;
5. the z-buffer: two interpenetrating triangles, nearest one wins per pixel;
6. near-plane clipping: a ground plane seen from a low camera;
7. MSAA: coverage at 1, 4 and 8 Direct3D sample positions per pixel.

Uses ``softrice.rasterize``, ``softrice.coverage_count``, ``softrice.raster.SAMPLE_POSITIONS``
and ``SUBPIXEL``, ``softrice.transforms`` (camera of step 6), ``softrice.scenes.primitives``
(the ground plane) and ``softrice.images`` (colour maps, upscaling, contact sheets).

Run: ``python lessons/01_triangles.py`` (``--no-pause`` to run through, ``--width/--height``
for the size of the small pixel grids, default 16 x 12).
"""

from __future__ import annotations

import sys
from dataclasses import dataclass

import numpy as np
from _lesson import (
    Lesson,
    draw_dots,
    draw_polyline,
    draw_text,
    parser,
    pixel_centres,
    run,
    zoom,
)

import softrice as sr
from softrice import images, transforms
from softrice.raster import SAMPLE_POSITIONS, SUBPIXEL
from softrice.scenes import primitives

NAME = "01_triangles"
TITLE = "Lesson 01 -- Triangles: edge functions, the top-left rule, snapping, the z-buffer"
TEST_ARGS = ["--width", "12", "--height", "9"]
PANEL = 384  # target width of one enlarged panel, in PNG pixels
WHITE, BLACK = (1.0, 1.0, 1.0), (0.0, 0.0, 0.0)
YELLOW, CYAN = (1.0, 0.9, 0.1), (0.1, 0.9, 1.0)


@dataclass
class State:
    width: int
    height: int
    seed: int

    def factor(self, scale: int = 1) -> int:
        """Enlargement that makes a (scale W) x (scale H) grid about PANEL pixels wide."""
        return max(3, PANEL // (self.width * scale))


# ---------------------------------------------------------------------------------------------
# the small tools of this lesson


def window_to_clip(xy, width: int, height: int, z=0.0, w=1.0) -> np.ndarray:
    """Clip coordinates (N, 4) of window positions ``xy`` (N, 2) in pixels, y down.

    The inverse of the viewport mapping: ``x_ndc = 2x/W - 1``, ``y_ndc = 1 - 2y/H``, and
    ``z_ndc = z``. All four coordinates are multiplied by ``w``: the divide by w undoes it.
    """
    xy = np.asarray(xy, dtype=np.float64)
    x_ndc = 2.0 * xy[:, 0] / width - 1.0
    y_ndc = 1.0 - 2.0 * xy[:, 1] / height
    z_ndc = np.broadcast_to(np.asarray(z, dtype=np.float64), x_ndc.shape)
    w = np.broadcast_to(np.asarray(w, dtype=np.float64), x_ndc.shape)
    return np.stack([x_ndc, y_ndc, z_ndc, np.ones_like(x_ndc)], axis=1) * w[:, None]


def snap(xy) -> np.ndarray:
    """Window positions rounded to the rasterizer's 1/256-pixel grid (as ``raster.py`` does)."""
    return np.floor(np.asarray(xy, dtype=np.float64) * SUBPIXEL + 0.5) / SUBPIXEL


def edge_function(a, b, p) -> np.ndarray:
    """E_ab(p) = (b_x - a_x)(p_y - a_y) - (b_y - a_y)(p_x - a_x), for points p (..., 2)."""
    return (b[0] - a[0]) * (p[..., 1] - a[1]) - (b[1] - a[1]) * (p[..., 0] - a[0])


def clockwise(tri: np.ndarray) -> np.ndarray:
    """The triangle (3, 2) ordered so its area is positive in y-down window coordinates."""
    return tri if edge_function(tri[0], tri[1], tri[2]) > 0 else tri[[0, 2, 1]]


def edge_values(tri, width: int, height: int) -> np.ndarray:
    """(3, H, W): E_k at every pixel centre, E_k for the edge opposite vertex k."""
    v = snap(clockwise(np.asarray(tri, dtype=np.float64)))
    p = pixel_centres(width, height).reshape(height, width, 2)
    return np.stack([edge_function(v[(k + 1) % 3], v[(k + 2) % 3], p) for k in range(3)])


def naive_count(triangles, width: int, height: int) -> np.ndarray:
    """How many triangles cover each pixel centre with "E >= 0 on every edge" (no tie rule).

    A teaching illustration of the rule the rasterizer does *not* use.
    """
    count = np.zeros((height, width), np.int32)
    for tri in triangles:
        count += np.all(edge_values(tri, width, height) >= 0, axis=0)
    return count


def edge_kind(a, b) -> str:
    """Top-left classification of edge a -> b of a clockwise (y-down) triangle."""
    dy, dx = b[1] - a[1], b[0] - a[0]
    if dy == 0 and dx > 0:
        return "top"
    return "left" if dy < 0 else "bottom/right"


def describe_edges(xy: np.ndarray, face) -> str:
    """'edge 01 top, edge 12 bottom/right, ...' for the three edges of one face."""
    a, b, c = (int(v) for v in face)
    return ", ".join(f"edge {p}{q} {edge_kind(xy[p], xy[q])}" for p, q in ((a, b), (b, c), (c, a)))


def coverage(xy, faces, width: int, height: int, samples: int = 1) -> np.ndarray:
    """softrice.coverage_count of triangles given in window coordinates."""
    clip = window_to_clip(xy, width, height)
    return sr.coverage_count(clip, np.asarray(faces), width, height, samples=samples)


def panel(
    image, factor: int, triangles=(), dots: bool = True, grid: bool = True, thickness: int = 2
) -> np.ndarray:
    """An enlarged picture with triangle outlines (white) and pixel centres (dots)."""
    h, w = np.asarray(image).shape[:2]
    canvas = zoom(image, factor, grid=grid)
    for tri in triangles:
        draw_polyline(canvas, tri, factor, WHITE, thickness=thickness)
    if dots:
        size = max(2, factor // 10)
        draw_dots(canvas, pixel_centres(w, h), factor, WHITE, size=size, outline=BLACK)
    return canvas


def label_vertices(canvas: np.ndarray, tri: np.ndarray, factor: int) -> np.ndarray:
    """Write v0, v1, v2 next to the vertices, on the side away from the triangle."""
    centre = tri.mean(axis=0)
    for k, v in enumerate(tri):
        away = (v - centre) / np.linalg.norm(v - centre)
        draw_text(canvas, f"v{k}", v + 0.7 * away - [0.4, 0.4], factor)
    return canvas


def count_to_rgb(count: np.ndarray) -> np.ndarray:
    return images.count_to_rgb(np.asarray(count, dtype=np.int32))


def sheet(pictures: dict[str, np.ndarray], columns: int | None = None) -> np.ndarray:
    return images.contact_sheet(list(pictures.values()), list(pictures), columns, font_size=14)


# ---------------------------------------------------------------------------------------------
# step 1: edge functions


def example_triangle(width: int, height: int) -> np.ndarray:
    """A triangle of general shape, scaled to the grid (its vertices are not on centres)."""
    return np.array([[2.3, 1.4], [14.1, 5.2], [5.6, 10.7]]) * [width / 16, height / 12]


def step_edge_functions(lesson: Lesson, s: State) -> None:
    w, h = s.width, s.height
    tri = example_triangle(w, h)
    e = edge_values(tri, w, h)
    ours = np.all(e >= 0, axis=0)
    count = coverage(tri, [[0, 1, 2]], w, h)
    hi = float(np.abs(e).max())
    f = s.factor()
    pictures = {}
    for k in range(3):
        a, b = (k + 1) % 3, (k + 2) % 3
        img = panel(images.colormap(e[k], "coolwarm", -hi, hi), f, [tri], thickness=1)
        draw_polyline(img, tri[[a, b]], f, YELLOW, closed=False, thickness=4)
        pictures[f"E{k}: edge v{a}->v{b} (yellow); red > 0, blue < 0"] = label_vertices(img, tri, f)
    img = label_vertices(panel(count_to_rgb(count), f, [tri]), tri, f)
    pictures["E0 >= 0 and E1 >= 0 and E2 >= 0: covered (grey)"] = img
    lesson.step(
        "Edge functions",
        f"""
        A triangle is the region on the inner side of its three edges. For an edge from a to
        b, the edge function

            E_ab(p) = (b_x - a_x)(p_y - a_y) - (b_y - a_y)(p_x - a_x)

        is zero on the line through a and b, positive on one side and negative on the other,
        and it grows linearly with the distance from the line. The rasterizer orders the
        vertices so that the triangle's area is positive (clockwise on the screen, whose y
        axis points down); then a pixel centre p is inside exactly when all three edge
        functions are >= 0. Divided by twice the area, E_k is the screen-space barycentric
        coordinate of vertex k.

        The picture shows E0, E1 and E2 of one triangle evaluated at the centres (the dots)
        of a {w} x {h} pixel grid: red is positive, blue negative, grey zero; E_k belongs to
        the edge opposite vertex k, drawn in yellow. The fourth panel is the AND of the
        three signs, the coverage, as softrice.coverage_count computes it (grey = covered,
        black = not).
        """,
        {"edge_functions": sheet(pictures, columns=2)},
        [
            f"covered pixels, all three E >= 0 (this lesson): {int(ours.sum())}",
            f"covered pixels, softrice.coverage_count:         {int(count.sum())}",
            f"the same pixels: {bool(np.array_equal(ours, count == 1))}",
        ],
    )


# ---------------------------------------------------------------------------------------------
# step 2: the top-left rule


def shared_edge_quad(width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    """A square of side n with corners on pixel centres, cut along its diagonal.

    Returns window positions (4, 2) and faces (2, 3); both triangles are clockwise on screen.
    The diagonal, the top and the left side run through pixel centres.
    """
    n = max(2, min(width, height) - 4)
    x0, y0 = (width - n) // 2 + 0.5, (height - n) // 2 + 0.5
    xy = np.array([[x0, y0], [x0 + n, y0], [x0 + n, y0 + n], [x0, y0 + n]])
    return xy, np.array([[0, 1, 2], [0, 2, 3]])


def shared_edge_counts(width: int, height: int) -> dict[str, np.ndarray]:
    """Coverage counts of the shared-edge quad: naive rule, top-left rule, and the owner ids."""
    xy, faces = shared_edge_quad(width, height)
    raster = sr.rasterize(window_to_clip(xy, width, height), faces, width, height)
    return {
        "naive": naive_count(xy[faces], width, height),
        "top_left": coverage(xy, faces, width, height),
        "owner": raster.triangle,
    }


def step_top_left_rule(lesson: Lesson, s: State) -> None:
    w, h = s.width, s.height
    xy, faces = shared_edge_quad(w, h)
    c = shared_edge_counts(w, h)
    n = int(xy[1, 0] - xy[0, 0])
    tris = xy[faces]
    f = s.factor()
    kinds = [f"triangle {t}: " + describe_edges(xy, face) for t, face in enumerate(faces)]
    pictures = {
        "naive rule E >= 0 (teaching only): red = twice": panel(count_to_rgb(c["naive"]), f, tris),
        "top-left rule (softrice): grey = once": panel(count_to_rgb(c["top_left"]), f, tris),
        "which triangle owns each pixel": panel(images.ids_to_rgb(c["owner"]), f, tris),
    }
    on_diagonal = np.arange(n + 1)
    diag_rows = (xy[0, 1] - 0.5 + on_diagonal).astype(int)
    diag_cols = (xy[0, 0] - 0.5 + on_diagonal).astype(int)
    owners = sorted(set(c["owner"][diag_rows[:-1], diag_cols[:-1]].tolist()))
    lesson.step(
        "The top-left rule",
        f"""
        Two triangles share the diagonal of a {n} x {n} pixel square whose corners, top side,
        left side and diagonal all pass exactly through pixel centres (vertices 0 1 2 3
        clockwise from the top left; triangle 0 = 0 1 2, triangle 1 = 0 2 3). A centre on the
        shared edge has E = 0 for both triangles.

        The naive rule "inside when E >= 0 on every edge" (computed in this lesson with NumPy,
        NOT what softrice does) draws those centres for both triangles: they are covered twice
        (red). With blending or a stencil count that shows as a seam.

        The top-left rule breaks the tie: a centre exactly on an edge belongs to the triangle
        only if that edge is a top edge (horizontal, triangle below it) or a left edge (going
        up on screen in clockwise order). Every edge is top/left for at most one of the two
        triangles that share it, so each centre is drawn exactly once, and a square with
        corners on centres covers exactly n x n pixels, its area.
        """,
        {"top_left_rule": sheet(pictures, columns=3)},
        [
            *kinds,
            "",
            f"naive rule:    {int((c['naive'] > 0).sum())} pixels covered, "
            f"{int((c['naive'] == 2).sum())} of them twice",
            f"top-left rule: {int((c['top_left'] > 0).sum())} pixels covered "
            f"(n x n = {n * n}), max count {int(c['top_left'].max())}",
            f"the {n} covered centres on the diagonal belong to triangle(s) "
            + ", ".join(str(t) for t in owners),
        ],
    )


# ---------------------------------------------------------------------------------------------
# step 3: sub-pixel snapping


SNAP_OFFSETS = (0.0, 0.1, 0.2, 0.3, 0.4, 1.0)


def sliver(width: int, height: int) -> np.ndarray:
    """A long thin triangle, less than a pixel thick over most of its length."""
    return np.array(
        [[1.3, 0.3 * height], [width - 1.2, 0.42 * height], [width - 1.7, 0.5 * height]]
    )


def sliver_coverage(width: int, height: int) -> list[np.ndarray]:
    """Coverage of the sliver moved down by each of SNAP_OFFSETS pixels."""
    tri = sliver(width, height)
    return [coverage(tri + [0.0, dy], [[0, 1, 2]], width, height) for dy in SNAP_OFFSETS]


def step_snapping(lesson: Lesson, s: State) -> None:
    w, h = s.width, s.height
    tri = sliver(w, h)
    counts = sliver_coverage(w, h)
    f = s.factor()
    area = abs(edge_function(*snap(tri))) / 2
    pictures = {
        f"moved down {dy:.1f} px: {int(c.sum())} pixels covered": panel(
            count_to_rgb(c), f, [snap(tri + [0.0, dy])]
        )
        for dy, c in zip(SNAP_OFFSETS, counts, strict=True)
    }
    rows = ["offset  y (pixels)  y_fixed  snapped y   error (pixels)"]
    for dy in SNAP_OFFSETS:
        y = tri[0, 1] + dy
        fixed = int(np.floor(y * SUBPIXEL + 0.5))
        rows.append(f"{dy:6.4f}  {y:10.6f}  {fixed:7d}  {fixed / SUBPIXEL:9.6f}  "
                    f"{fixed / SUBPIXEL - y:+.6f}")  # fmt: skip
    shifted = np.array_equal(counts[-1][1:], counts[0][:-1]) and not counts[-1][0].any()
    lesson.step(
        "Sub-pixel snapping",
        f"""
        Before any edge function is evaluated, every vertex is rounded to a grid of 1/256
        pixel (8 sub-pixel bits): x_fixed = floor(256 x + 0.5). Edge functions of snapped
        vertices are exact integers, so every pixel gets the same, exact answer no matter
        in which order triangles or pixels are processed, and the tie rule of the previous
        step can test "E == 0" exactly.

        The picture draws a thin triangle ({area:.2f} pixels of area, outlined at its snapped
        position) moved down by 0.1 pixel at a time, and by a whole pixel in the last panel.
        Coverage changes only a pixel or two at a time as the triangle slides over the pixel
        centres: each row's run of covered pixels moves along the triangle, and about
        {area:.0f} pixels are covered at every offset, the triangle's area. Moving by a whole
        pixel shifts the coverage by exactly one row: {shifted}.

        The first vertex's y coordinate before and after snapping:
        """,
        {"snapping": sheet(pictures, columns=3)},
        rows,
    )


# ---------------------------------------------------------------------------------------------
# step 4: watertight meshes


def fan_mesh(width: int, height: int, spokes: int = 24) -> tuple[np.ndarray, np.ndarray]:
    """A fan of triangles around a hub on a pixel centre, reaching far past the grid.

    Rim vertices sit on pixel centres too, so the spokes at multiples of 45 degrees (and a
    few others) run exactly through rows of centres.
    """
    hub = np.array([width // 2 + 0.5, height // 2 + 0.5])
    radius = 2 * (width + height)
    angles = 2 * np.pi * np.arange(spokes) / spokes
    rim = hub + np.round(radius * np.stack([np.cos(angles), np.sin(angles)], axis=1))
    xy = np.vstack([hub, rim])
    k = np.arange(spokes)
    return xy, np.stack([np.zeros(spokes, int), 1 + k, 1 + (k + 1) % spokes], axis=1)


def jittered_grid(width: int, height: int, seed: int, cells: int = 6):
    """A grid of cells x cells quads over (and past) the whole window, inner vertices jittered
    by up to 0.3 cell and each quad cut along a random diagonal."""
    rng = np.random.default_rng(seed)
    xs = np.linspace(-1.0, width + 1.0, cells + 1)
    ys = np.linspace(-1.0, height + 1.0, cells + 1)
    x, y = np.meshgrid(xs, ys)
    inner = np.zeros_like(x, dtype=bool)
    inner[1:-1, 1:-1] = True
    x = x + inner * rng.uniform(-0.3, 0.3, x.shape) * (xs[1] - xs[0])
    y = y + inner * rng.uniform(-0.3, 0.3, y.shape) * (ys[1] - ys[0])
    faces = []
    for i in range(cells):
        for j in range(cells):
            a, b = i * (cells + 1) + j, i * (cells + 1) + j + 1
            c, d = a + cells + 1, b + cells + 1
            flip = rng.random() < 0.5
            faces += [(a, b, d), (a, d, c)] if flip else [(a, b, c), (b, d, c)]
    return np.stack([x.ravel(), y.ravel()], axis=1), np.array(faces)


def mesh_counts(width: int, height: int, seed: int) -> dict[str, np.ndarray]:
    """Coverage counts of the fan and the jittered grid on a (2W, 2H) grid."""
    w, h = 2 * width, 2 * height
    return {
        "fan": coverage(*fan_mesh(w, h), w, h),
        "grid": coverage(*jittered_grid(w, h, seed), w, h),
    }


def mesh_panel(xy, faces, w, h, factor) -> tuple[np.ndarray, np.ndarray]:
    """Triangle ids and coverage count of a mesh, enlarged, with its edges drawn."""
    raster = sr.rasterize(window_to_clip(xy, w, h), faces, w, h)
    count = coverage(xy, faces, w, h)
    tris = xy[faces]
    ids = panel(images.ids_to_rgb(raster.triangle), factor, tris, dots=False, thickness=1)
    return ids, panel(count_to_rgb(count), factor, tris, dots=False, thickness=1)


def step_watertight(lesson: Lesson, s: State) -> None:
    w, h = 2 * s.width, 2 * s.height
    f = s.factor(2)
    fan, grid = fan_mesh(w, h), jittered_grid(w, h, s.seed)
    counts = mesh_counts(s.width, s.height, s.seed)
    fan_ids, fan_count = mesh_panel(*fan, w, h, f)
    grid_ids, grid_count = mesh_panel(*grid, w, h, f)
    pictures = {
        f"fan of {len(fan[1])} triangles": fan_ids,
        "fan: coverage count": fan_count,
        f"jittered grid, {len(grid[1])} triangles (seed {s.seed})": grid_ids,
        "grid: coverage count": grid_count,
    }
    fc, gc = counts["fan"], counts["grid"]
    lesson.step(
        "Watertight meshes",
        f"""
        A mesh is watertight when neighbouring triangles share their edges exactly. The
        rasterizer then covers every pixel of the mesh exactly once: no cracks (count 0,
        black) and no double coverage (count 2, red). Snapping makes shared edges identical
        in both triangles, and the top-left rule gives every centre on an edge to one side.

        Two meshes on a {w} x {h} grid, both larger than the grid: a fan whose {len(fan[1])}
        thin triangles meet at a hub exactly on a pixel centre (that centre lies on every
        spoke; several spokes run through rows of centres), and a grid of jittered quads
        cut along random diagonals. Left: which triangle owns each pixel; right: how many
        triangles cover it (softrice.coverage_count).
        """,
        {"watertight": sheet(pictures, columns=2)},
        [
            f"fan:           coverage count min {fc.min()}, max {fc.max()}",
            f"jittered grid: coverage count min {gc.min()}, max {gc.max()}",
        ],
    )


# ---------------------------------------------------------------------------------------------
# step 5: the z-buffer


def crossing_triangles(width: int, height: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Two triangles that pass through each other: window xy (6, 2), z_ndc (6,), faces (2, 3).

    Triangle 0 recedes from left to right, triangle 1 from top to bottom.
    """
    xy = np.array([[0.05, 0.15], [0.95, 0.3], [0.2, 0.95], [0.5, 0.02], [0.95, 0.85], [0.05, 0.7]])
    z = np.array([-0.6, 0.6, -0.6, -0.6, 0.6, 0.2])
    return xy * [width, height], z, np.array([[0, 1, 2], [3, 4, 5]])


def depth_plane(xy: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Coefficients (a, b, c) of the screen-space depth plane d = a x + b y + c."""
    return np.linalg.solve(np.column_stack([xy, np.ones(3)]), d)


def inside(tri: np.ndarray, p: np.ndarray) -> np.ndarray:
    """(K,) bool: points p (K, 2) inside or on the triangle (3, 2)."""
    v = clockwise(tri)
    return np.all([edge_function(v[k], v[(k + 1) % 3], p) >= 0 for k in range(3)], axis=0)


def intersection_points(xy, z, faces, width: int, height: int) -> np.ndarray:
    """Window points (K, 2) on the line where the two triangles' depths are equal."""
    planes = [depth_plane(xy[f], (z[f] + 1) / 2) for f in faces]
    g = planes[0] - planes[1]  # g0 x + g1 y + g2 = 0 on the line
    t = np.linspace(0.0, max(width, height), 40 * max(width, height))
    if abs(g[1]) > abs(g[0]):
        p = np.stack([t, -(g[0] * t + g[2]) / g[1]], axis=1)
    else:
        p = np.stack([-(g[1] * t + g[2]) / g[0], t], axis=1)
    keep = inside(xy[faces[0]], p) & inside(xy[faces[1]], p)
    return p[keep]


def step_z_buffer(lesson: Lesson, s: State) -> None:
    w, h = 2 * s.width, 2 * s.height
    xy, z, faces = crossing_triangles(w, h)
    clip = window_to_clip(xy, w, h, z=z)
    r = sr.rasterize(clip, faces, w, h)
    reverse = sr.rasterize(clip, faces[::-1].copy(), w, h)
    same = np.array_equal(np.where(reverse.triangle >= 0, 1 - reverse.triangle, -1), r.triangle)
    f = s.factor(2)
    tris = xy[faces]
    line = intersection_points(xy, z, faces, w, h)
    pictures = {
        "depth buffer (near = white, far = black)": images.depth_to_grey(r.depth),
        "nearest triangle id per pixel": images.ids_to_rgb(r.triangle),
    }
    for name, image in pictures.items():
        pictures[name] = draw_dots(panel(image, f, tris, dots=False, thickness=1), line, f, YELLOW)
    won = [int((r.triangle == t).sum()) for t in range(2)]
    d = r.depth[r.depth < 1]
    lesson.step(
        "The z-buffer",
        """
        Each pixel keeps the window depth d = (z_ndc + 1) / 2 of the nearest surface seen so
        far, starting from 1.0 (the far plane). A triangle's depth is interpolated linearly
        in screen space from its three vertices (z_ndc is an affine function of screen x and
        y) and the pixel is overwritten only where the new depth is smaller.

        Triangle 0 recedes from left to right, triangle 1 from top to bottom; they pass
        through each other. Where their depth planes are equal the winner changes: that is
        the straight intersection line (drawn in yellow) you see in both pictures, though
        neither triangle has an edge there. The result does not depend on the order in
        which the triangles are drawn (only exact ties go to the earlier triangle).
        """,
        {"z_buffer": sheet(pictures, columns=2)},
        [
            f"pixels won: triangle 0 {won[0]}, triangle 1 {won[1]}",
            f"window depth of the covered pixels: {d.min():.3f} .. {d.max():.3f}",
            f"same picture when drawn in the other order: {same}",
        ],
    )


# ---------------------------------------------------------------------------------------------
# step 6: near-plane clipping


def ground_view(width: int, height: int):
    """Clip coordinates and faces of a 40 m ground plane seen from 0.3 m above it."""
    plane = primitives.plane(40.0, subdivisions=20)
    view = transforms.look_at((0.0, 0.3, 1.0), (0.0, 0.0, -7.0))
    proj = transforms.perspective(70.0, width / height, 0.1, 100.0)
    return transforms.to_clip(plane.positions, proj @ view), plane.faces


def crosses_near_plane(clip: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(M,) bool: triangles with vertices on both sides of the near plane z = -w."""
    inside = clip[:, 2] >= -clip[:, 3]
    n_in = inside[faces].sum(axis=1)
    return (n_in > 0) & (n_in < 3)


def divided_without_clipping(clip: np.ndarray) -> np.ndarray:
    """The wrong way, for illustration: divide by w even where w < 0, keep z_ndc = 0.

    Returns clip coordinates with w = 1 that land where a rasterizer without clipping would
    put the vertices (behind-the-camera vertices end up mirrored through the centre).
    """
    w = np.where(np.abs(clip[:, 3]) < 1e-9, 1e-9, clip[:, 3])
    ndc = clip[:, :2] / w[:, None]
    return np.column_stack([ndc, np.zeros(len(clip)), np.ones(len(clip))])


def highlight(ids: np.ndarray, keep: np.ndarray) -> np.ndarray:
    """Triangle id colours, in grey except for the triangles where ``keep[id]`` is True."""
    rgb = images.ids_to_rgb(ids)
    dim = (ids >= 0) & ~keep[np.maximum(ids, 0)]
    rgb[dim] = 0.2 + 0.3 * rgb[dim].mean(axis=-1, keepdims=True)
    return rgb


def step_clipping(lesson: Lesson, s: State) -> None:
    w, h = 8 * s.width, 8 * s.height
    clip, faces = ground_view(w, h)
    r = sr.rasterize(clip, faces, w, h)
    crossing = crosses_near_plane(clip, faces)
    wrong = sr.rasterize(divided_without_clipping(clip), faces[crossing], w, h).triangle
    wrong = np.where(wrong >= 0, np.flatnonzero(crossing)[np.maximum(wrong, 0)], -1)
    f = max(2, s.factor(8))
    pictures = {
        "clipped: triangles cut by the near plane in colour": highlight(r.triangle, crossing),
        "depth buffer (near = white)": images.depth_to_grey(r.depth),
        "WRONG: the same triangles divided by w < 0": highlight(wrong, crossing),
    }
    pictures = {k: zoom(v, f, grid=False) for k, v in pictures.items()}
    st = r.stats
    lesson.step(
        "Near-plane clipping",
        f"""
        A camera 0.3 m above a 40 m ground plane looks towards the horizon. The plane's 2 m
        cells reach behind the camera: {int((clip[:, 3] < 0).sum())} of its {len(clip)}
        vertices have w < 0. Triangles entirely outside one clip plane are dropped. Triangles
        that cross the near plane z = -w are clipped in homogeneous clip space
        (Sutherland-Hodgman): the part in front of the plane is kept as a polygon and split
        into a fan of triangles. Each piece keeps its original triangle id, and its
        barycentrics still refer to the original three vertices.

        Left: the clipped triangles in colour, the others grey. Middle: the depth buffer.
        Right, for illustration only (this lesson computes it, softrice never does this):
        the crossing triangles when every vertex is simply divided by its w. A vertex behind
        the camera (w < 0) lands mirrored through the centre of the screen, and the triangle
        covers pixels it should never touch.
        """,
        {"near_plane_clipping": sheet(pictures, columns=3)},
        [
            f"RasterResult.stats: {st}",
            f"clipped = {st['clipped']}; triangles crossing z = -w (counted here): "
            f"{int(crossing.sum())}",
        ],
    )


# ---------------------------------------------------------------------------------------------
# step 7: MSAA


MSAA_SAMPLES = (1, 4, 8)


def msaa_edge(width: int, height: int) -> np.ndarray:
    """A large triangle of which only one slanted edge crosses the grid."""

    def y(x):
        return height * (0.85 - 0.6 * x / width)

    x0, x1 = -0.5 * width, 1.5 * width
    return np.array([[x0, y(x0)], [x1, y(x1)], [x1, 3.0 * height]])


def msaa_coverage(width: int, height: int) -> dict[int, np.ndarray]:
    """Samples -> (S, H, W) coverage of msaa_edge's triangle (S = 1 gets a sample axis too)."""
    tri = msaa_edge(width, height)
    out = {}
    for n in MSAA_SAMPLES:
        c = coverage(tri, [[0, 1, 2]], width, height, samples=n)
        out[n] = c.reshape(n, height, width)
    return out


def sample_panel(n: int, covered: np.ndarray, pixel, tri: np.ndarray, size: int) -> np.ndarray:
    """One pixel enlarged to size x size, 1/16-pixel grid, the edge and the n sample positions
    (yellow = covered, cyan = not)."""
    row, col = pixel
    canvas = images.upscale(np.full((16, 16, 3), 0.12, np.float32), size // 16, grid=True)
    f = size // 16 * 16  # canvas pixels per window pixel
    draw_polyline(canvas, tri - [col, row], f, WHITE, thickness=3)
    centre = np.array([0.5, 0.5])
    draw_dots(canvas, centre[None], f, (0.6, 0.6, 0.6), size=5)
    for (dx, dy), hit in zip(SAMPLE_POSITIONS[n], covered, strict=True):
        pos = centre + np.array([dx, dy]) / 16
        draw_dots(canvas, pos[None], f, YELLOW if hit else CYAN, size=max(9, f // 16 * 2))
    return canvas


def step_msaa(lesson: Lesson, s: State) -> None:
    w, h = s.width, s.height
    tri = msaa_edge(w, h)
    cov = msaa_coverage(w, h)
    frac8 = cov[8].mean(axis=0)
    row, col = np.unravel_index(np.argmin(np.abs(frac8 - 0.5)), frac8.shape)
    f = s.factor()
    pictures = {}
    for n in MSAA_SAMPLES:
        frac = cov[n].mean(axis=0)
        levels = len(np.unique(frac))
        img = panel(frac, f, [tri], dots=False)
        draw_polyline(img, [[col, row], [col + 1, row], [col + 1, row + 1], [col, row + 1]], f,
                      YELLOW, thickness=3)  # fmt: skip
        pictures[f"{n} sample(s): covered fraction, {levels} grey levels"] = img
    size = f * w // 2 // 16 * 16  # the close-ups: half a panel wide, a multiple of 16
    for n in MSAA_SAMPLES:
        pictures[
            f"row {row}, col {col}, {n} sample(s): {int(cov[n][:, row, col].sum())} covered"
        ] = sample_panel(n, cov[n][:, row, col], (row, col), tri, size)
    positions = [f"{n} sample(s): {SAMPLE_POSITIONS[n]}" for n in MSAA_SAMPLES]
    lesson.step(
        "MSAA: several samples per pixel",
        """
        With one sample per pixel an edge is a staircase: a pixel is either covered or not.
        Multisample anti-aliasing (MSAA) tests coverage (and depth) at several sample
        positions inside each pixel and keeps a depth and triangle id per sample; the
        fraction of covered samples is how much of the pixel the triangle covers, which a
        resolve turns into a blended colour. The same edge functions and top-left rule are
        evaluated at each sample position instead of the pixel centre.

        Top row: the covered fraction per pixel for 1, 4 and 8 samples (black 0, white 1);
        more samples give more grey levels along the edge. Bottom row: the pixel outlined in
        yellow, enlarged on a 1/16-pixel grid, with the standard Direct3D sample positions
        (softrice.raster.SAMPLE_POSITIONS, in 1/16 pixel from the centre, y down; yellow =
        covered, cyan = not). They are irregular on purpose: no two samples share a row or a
        column, so even a nearly horizontal or vertical edge crosses them one at a time and
        gets all S + 1 levels of coverage (0 to S covered samples).
        """,
        {"msaa": sheet(pictures, columns=3)},
        positions,
    )


# ---------------------------------------------------------------------------------------------


STEPS = (
    step_edge_functions,
    step_top_left_rule,
    step_snapping,
    step_watertight,
    step_z_buffer,
    step_clipping,
    step_msaa,
)

INTRO = """
    How does a rasterizer decide which pixels a triangle covers, and which of several
    triangles a pixel shows? This lesson draws tiny triangles on small pixel grids with
    softrice.rasterize and softrice.coverage_count and enlarges every pixel, so you can
    check each rule by eye. Window coordinates are in pixels with y pointing down; pixel
    (row i, column j) has its centre at (j + 0.5, i + 0.5), and coverage is decided at
    that centre. The lesson builds clip coordinates from window positions with
    x_ndc = 2x/W - 1 and y_ndc = 1 - 2y/H (the inverse of the viewport mapping).
"""


def main(argv: list[str] | None = None) -> int:
    args = parser(NAME, __doc__, width=16, height=12).parse_args(argv)
    if args.width < 8 or args.height < 6:
        print("lesson 01 needs --width >= 8 and --height >= 6", file=sys.stderr)
        return 2
    return run(TITLE, INTRO, STEPS, args, State(args.width, args.height, args.seed))


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
