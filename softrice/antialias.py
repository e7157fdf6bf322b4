"""Anti-aliasing: shade the MSAA samples of edge pixels and box-resolve them.

With ``samples = S > 1`` the rasterizer keeps a triangle id per sample (``raster.py``, the
Direct3D standard positions). Shading every sample costs S times a frame, so softrice shades
as MSAA hardware does, *once per primitive per pixel* (Akeley, "Reality Engine Graphics",
SIGGRAPH 1993; the Direct3D 11 multisample rules):

1. The pixel-centre frame is rendered as with one sample: G-buffer, shadows, obscurance and
   colour ``C(p)`` at the centre of each pixel ``p``, seeing triangle ``t_c(p)``.
2. For every pixel and every triangle ``t != t_c(p)`` that covers some of its samples (an
   *edge fragment*), the triangle is shaded once, at the first of those samples: its
   perspective-correct barycentrics there, a G-buffer point, a shadow lookup, the
   obscurance of the neighbouring pixel centre nearest in view depth.
3. The box resolve averages the samples' colours in linear light,

       image(p) = (1/S) sum_j colour(t_j),     coverage(p) = #{j : t_j >= 0} / S,

   where a sample on ``t_c(p)`` takes ``C(p)`` and an empty sample contributes nothing:
   ``image`` is premultiplied by ``coverage``, and the display blends the background in with
   ``1 - coverage`` (``deferred.to_display``).

A pixel whose samples all see its centre's triangle keeps ``C(p)`` bit for bit, so interiors
equal the one-sample frame; an edge pixel's value estimates the area each surface covers
(within 1/S for a straight edge: ``tests/test_antialias.py``). Shadow edges inside a
triangle are not anti-aliased (one shadow lookup per triangle per pixel). The cost is the
second rasterization and the edge fragments' shading (``benchmarks/antialias.py``, which
with ``--crops DIR`` also writes aliased and resolved crops side by side).

References: K. Akeley, "Reality Engine Graphics", SIGGRAPH 1993 (multisampling);
Direct3D 11.3 functional specification, multisample anti-aliasing rules.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from softrice.deferred import shade
from softrice.gbuffer import GBuffer, gbuffer_at
from softrice.raster import SUBPIXEL, sample_offsets
from softrice.shadows.lookup import shadow_lookup
from softrice.shadows.splits import partition_index

if TYPE_CHECKING:  # pragma: no cover
    from softrice.pipeline import Frame

__all__ = [
    "EdgeFragments",
    "edge_fragments",
    "neighbour_values",
    "resolve",
    "resolve_frame",
    "sample_barycentrics",
]


@dataclass
class EdgeFragments:
    """The (pixel, triangle) pairs an MSAA pixel needs beyond its centre's triangle.

    Attributes
    ----------
    pixel : numpy.ndarray
        (K,) int64 flat pixel index ``row * W + col``.
    triangle : numpy.ndarray
        (K,) int32 face index.
    weight : numpy.ndarray
        (K,) int32 samples of the pixel that see the triangle.
    x, y : numpy.ndarray
        (K,) float64 window position (pixels, y down) of the first such sample.
    """

    pixel: np.ndarray
    triangle: np.ndarray
    weight: np.ndarray
    x: np.ndarray
    y: np.ndarray

    def __len__(self) -> int:
        return len(self.pixel)


def edge_fragments(sample_triangle: np.ndarray, centre_triangle: np.ndarray) -> EdgeFragments:
    """The edge fragments of an MSAA visibility buffer (module docstring, step 2).

    Parameters
    ----------
    sample_triangle : numpy.ndarray
        (S, H, W) int triangle id per sample, -1 where empty (``rasterize(..., samples=S)``).
    centre_triangle : numpy.ndarray
        (H, W) int triangle id at the pixel centres (``rasterize(..., samples=1)``).

    Returns
    -------
    EdgeFragments
        One entry per pixel and triangle other than the centre's, ordered by pixel.

    Examples
    --------
    One pixel, 4 samples: two see triangle 7 (the centre's), one triangle 3, one nothing.

    >>> f = edge_fragments(np.array([7, 3, 7, -1]).reshape(4, 1, 1), np.array([[7]]))
    >>> f.triangle.tolist(), f.weight.tolist(), (f.x + 0.0).tolist(), (f.y + 0.0).tolist()
    ([3], [1], [0.875], [0.375])
    """
    samples, height, width = sample_triangle.shape
    extra = (sample_triangle >= 0) & (sample_triangle != centre_triangle[None])
    j, row, col = np.nonzero(extra)  # sample-major: the first hit of a pair has the lowest j
    pixel = row.astype(np.int64) * width + col
    t = sample_triangle[j, row, col].astype(np.int64)
    key = pixel * (int(t.max(initial=0)) + 1) + t
    _, first, weight = np.unique(key, return_index=True, return_counts=True)
    ox, oy = sample_offsets(samples)
    sel = j[first]
    return EdgeFragments(
        pixel=pixel[first],
        triangle=t[first].astype(np.int32),
        weight=weight.astype(np.int32),
        x=col[first] + 0.5 + ox[sel] / SUBPIXEL,
        y=row[first] + 0.5 + oy[sel] / SUBPIXEL,
    )


def sample_barycentrics(
    clip: np.ndarray,
    faces: np.ndarray,
    triangle: np.ndarray,
    x: np.ndarray,
    y: np.ndarray,
    width: int,
    height: int,
) -> tuple[np.ndarray, np.ndarray]:
    """Perspective-correct barycentrics and window depth of triangles at window points.

    The point of triangle ``(c_0, c_1, c_2)`` (clip space) seen through NDC ``(X, Y)`` has
    barycentrics ``b`` with ``sum_k b_k (x_k - X w_k) = 0``, ``sum_k b_k (y_k - Y w_k) = 0``
    and ``sum_k b_k = 1``, so ``b`` is the cross product of those two rows, normalised
    (homogeneous rasterization: Olano and Greer 1997). It holds for vertices behind the
    camera too; the window depth is ``(z/w + 1)/2`` of ``sum_k b_k c_k``.

    Parameters
    ----------
    clip : numpy.ndarray
        (N, 4) clip-space vertex positions that were rasterized.
    faces : numpy.ndarray
        (M, 3) vertex indices.
    triangle : numpy.ndarray
        (K,) face index per point.
    x, y : numpy.ndarray
        (K,) window positions in pixels (y down).
    width, height : int
        The target's size.

    Returns
    -------
    tuple of numpy.ndarray
        (K, 3) float32 barycentrics (clamped to the triangle) and (K,) float32 window depth.

    References
    ----------
    .. [1] M. Olano and T. Greer, "Triangle scan conversion using 2D homogeneous
       coordinates", Graphics Hardware 1997. https://doi.org/10.1145/258694.258723

    Examples
    --------
    The window point (0.5, 3.5) of the triangle of ``rasterize``'s example:

    >>> clip = np.array([[-1, -1, 0, 1], [1, -1, 0, 1], [-1, 1, 0, 1]], float)
    >>> b, d = sample_barycentrics(clip, np.array([[0, 1, 2]]), np.array([0]),
    ...                            np.array([0.5]), np.array([3.5]), 4, 4)
    >>> b.tolist(), d.tolist()
    ([[0.75, 0.125, 0.125]], [0.5])
    """
    c = clip[faces[triangle]]  # (K, 3 corners, 4)
    ndc_x = 2.0 * np.asarray(x, np.float64) / width - 1.0
    ndc_y = 1.0 - 2.0 * np.asarray(y, np.float64) / height
    r0 = c[..., 0] - ndc_x[:, None] * c[..., 3]
    r1 = c[..., 1] - ndc_y[:, None] * c[..., 3]
    b = np.cross(r0, r1)
    total = b.sum(axis=1, keepdims=True)
    b = b / np.where(total == 0.0, 1.0, total)
    b = np.clip(b, 0.0, None)  # snapping can put a sample a hair outside the exact triangle
    b /= np.maximum(b.sum(axis=1, keepdims=True), 1e-300)
    p = np.einsum("kc,kcd->kd", b, c)
    depth = np.clip((p[:, 2] / p[:, 3] + 1.0) * 0.5, 0.0, 1.0)
    return b.astype(np.float32), depth.astype(np.float32)


def neighbour_values(
    values: np.ndarray, view_depth: np.ndarray, pixel: np.ndarray, depth: np.ndarray
) -> np.ndarray:
    """For each point, ``values`` at the pixel centre of its 3 x 3 neighbourhood nearest in
    view depth (a screen-space quantity an edge fragment borrows); NaN if none has one.

    Parameters
    ----------
    values, view_depth : numpy.ndarray
        (H, W) per-pixel values and view depths, NaN where empty.
    pixel : numpy.ndarray
        (K,) flat pixel index of each point.
    depth : numpy.ndarray
        (K,) view depth of each point.

    Returns
    -------
    numpy.ndarray
        (K,) float32.

    Examples
    --------
    >>> v = np.array([[0.1, 0.9]]); z = np.array([[1.0, 5.0]])
    >>> neighbour_values(v, z, np.array([0]), np.array([4.5])).round(3).tolist()
    [0.9]
    """
    height, width = view_depth.shape
    row, col = np.divmod(pixel, width)
    best = np.full(len(pixel), np.inf)
    out = np.full(len(pixel), np.nan, np.float32)
    for dr in (-1, 0, 1):
        for dc in (-1, 0, 1):
            r, c = np.clip(row + dr, 0, height - 1), np.clip(col + dc, 0, width - 1)
            gap = np.abs(view_depth[r, c] - depth)
            take = (gap < best) & np.isfinite(values[r, c])
            best = np.where(take, gap, best)
            out = np.where(take, values[r, c], out).astype(np.float32)
    return out


def resolve(
    centre: np.ndarray,
    sample_triangle: np.ndarray,
    centre_triangle: np.ndarray,
    fragments: EdgeFragments,
    colour: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Box resolve (module docstring, step 3): the premultiplied image and its coverage.

    Parameters
    ----------
    centre : numpy.ndarray
        (H, W, 3) linear colour at the pixel centres, NaN where empty.
    sample_triangle, centre_triangle : numpy.ndarray
        (S, H, W) and (H, W) triangle ids, as in :func:`edge_fragments`.
    fragments : EdgeFragments
        The edge fragments.
    colour : numpy.ndarray
        (K, 3) linear colour of each fragment.

    Returns
    -------
    tuple of numpy.ndarray
        (H, W, 3) float32 image premultiplied by coverage (NaN where no sample is covered)
        and (H, W) float32 coverage in [0, 1].

    Examples
    --------
    A pixel with two samples on its centre's white triangle, one on a black one, one empty:

    >>> ids = np.array([7, 3, 7, -1]).reshape(4, 1, 1)
    >>> f = edge_fragments(ids, np.array([[7]]))
    >>> image, coverage = resolve(np.ones((1, 1, 3)), ids, np.array([[7]]), f, np.zeros((1, 3)))
    >>> image[0, 0].tolist(), coverage.tolist()
    ([0.5, 0.5, 0.5], [[0.75]])
    """
    samples, height, width = sample_triangle.shape
    on_centre = ((sample_triangle == centre_triangle[None]) & (centre_triangle[None] >= 0)).sum(0)
    total = np.where(on_centre[..., None] > 0, centre * on_centre[..., None], 0.0)
    total = total.reshape(-1, 3).astype(np.float64)
    count = on_centre.reshape(-1).astype(np.int64)
    np.add.at(total, fragments.pixel, np.asarray(colour, np.float64) * fragments.weight[:, None])
    np.add.at(count, fragments.pixel, fragments.weight)
    image = (total / samples).astype(np.float32).reshape(height, width, 3)
    coverage = (count / samples).astype(np.float32).reshape(height, width)
    image[coverage == 0] = np.nan
    return image, coverage


def _fragment_visibility(frame: Frame, fg: GBuffer, light_direction, lookup: dict | None):
    """The shadow lookup of the fragments, each in the cascade of its view depth."""
    shadows = frame.shadows
    if shadows is None or lookup is None:
        return None
    if not len(shadows.splits):  # nothing was visible to fit cascades to
        return np.ones(fg.shape, np.float32)
    z = np.clip(fg.view_depth.astype(np.float64), shadows.splits[0], shadows.splits[-1])
    shadows = replace(shadows, index=partition_index(z, shadows.splits))
    return shadow_lookup(fg, shadows, light_direction, frame.settings["shadow_filter"], **lookup)


def resolve_frame(
    frame: Frame,
    scene,
    clip: np.ndarray,
    sample_triangle: np.ndarray,
    lookup: dict | None,
    ambient: float = 0.25,
) -> tuple[np.ndarray, np.ndarray]:
    """The anti-aliased image of a pixel-centre frame (module docstring, steps 2 and 3).

    Parameters
    ----------
    frame : softrice.pipeline.Frame
        The frame rendered at the pixel centres (one sample).
    scene : softrice.Scene
        Its scene.
    clip : numpy.ndarray
        (N, 4) clip-space positions of ``scene.merged()`` that were rasterized.
    sample_triangle : numpy.ndarray
        (S, H, W) triangle id per MSAA sample.
    lookup : dict or None
        Keyword arguments of ``shadows.lookup.shadow_lookup`` (None without shadows).
    ambient : float, optional
        The sky's strength, as in ``deferred.shade``.

    Returns
    -------
    tuple of numpy.ndarray
        (H, W, 3) float32 premultiplied linear image and (H, W) float32 coverage
        (:func:`resolve`).

    Examples
    --------
    >>> import softrice as sr
    >>> frame = sr.render(sr.builtin_scene("sphere"), 40, 30, samples=4, shadow_size=64)
    >>> frame.coverage.shape, 0.0 < float(frame.coverage.mean()) < 1.0
    ((30, 40), True)
    """
    g, camera, geometry = frame.gbuffer, scene.camera, scene.merged()
    height, width = g.shape
    fragments = edge_fragments(sample_triangle, g.triangle)
    bary, depth = sample_barycentrics(clip, geometry.faces, fragments.triangle, fragments.x,
                                      fragments.y, width, height)  # fmt: skip
    column = (len(fragments), 1)
    fg = gbuffer_at(fragments.triangle.reshape(column), bary.reshape(*column, 3),
                    depth.reshape(column), geometry, camera.view, eye=camera.position)  # fmt: skip
    visibility = _fragment_visibility(frame, fg, scene.light.direction, lookup)
    obscurance = None
    if frame.settings.get("obscurance") is not None:
        near = neighbour_values(
            frame.obscurance, g.view_depth, fragments.pixel, fg.view_depth[:, 0]
        )
        obscurance = np.nan_to_num(near, nan=0.5).reshape(column)  # none near: a flat floor's
    colour = shade(fg, scene.light, visibility, obscurance, ambient=ambient)
    return resolve(frame.image, sample_triangle, g.triangle, fragments, colour[:, 0])
