"""Shadow-map lookups: the hard depth comparison, its biases, and percentage-closer filtering.

A shadow map stores, per texel, the window depth of the surface nearest to the light. A
visible point ``p`` (from the G-buffer) is lit when it is not farther from the light than
that surface:

    lit(p) = [ d(p) - bias <= D(texel(p)) ]

with ``d(p)`` its window depth in the light's orthographic view. Because the map is
sampled at texel centres, a surface compares against a slightly different depth than its
own and shadows itself in stripes ("shadow acne"). Three biases push the comparison apart:

* **constant**: subtract ``b_c`` (in window-depth units) from ``d(p)``;
* **slope-scaled**: subtract ``b_s * slope * texel / depth_range``, where ``slope`` is how
  fast the surface's light-space depth changes per unit across the map: ``tan(theta)``
  for the angle ``theta`` between normal and light (a surface at a grazing angle changes
  depth fastest across one texel; Williams 1978, the ``glPolygonOffset`` idea), and the
  gradient of the sheared depth ``z'`` for sheared SDSM;
* **normal offset**: look up ``p + b_n * texel * n`` instead of ``p`` (Holbert, "Normal
  Offset Shadows", 2011), which moves the sample off its own surface.

Too much bias detaches shadows from their casters ("peter panning"); lesson 03 shows both.
PCF taps lie up to ``reach`` texels from the centre, where a sloped receiver lies
``reach * slope`` texels deeper, so the slope bias grows to ``(b_s + reach) * slope``.

Three refinements (``Bias`` fields, all off by default):

* **receiver plane** (Isidoro, "Shadow Mapping: GPU-based Tips and Techniques", GDC 2006):
  instead of one biased depth for every tap, the receiver's tangent plane gives its window
  depth at every texel a tap reads, ``d(u', v') = d + g_u (u' - u) + g_v (v' - v)``, with
  ``(g_u, g_v) = d d / d(u, v)`` solved from two tangents of the surface mapped into the
  map (the 2 x 2 system of MJP's ``ComputeReceiverPlaneDepthBias``, fed with surface
  tangents instead of screen derivatives). softrice evaluates the plane at the centre of
  the texel compared, where the map's depth was sampled, so a planar receiver meets its own
  depth up to the rasterizer's sub-pixel snapping (half a step of 1/256 texel, times the
  gradient: :data:`SNAP`), and the reach term is not needed;
* **grazing normal offset**: the normal offset times ``1 - N.L`` (full at grazing light,
  none facing it), as in MJP's Shadows sample;
* **metres**: ``units="metres"`` gives the constant, slope and normal biases in world
  metres; each cascade converts them with its own texel size and depth range, so the same
  bias means the same distance in every cascade.

**Bilinear taps** (``tap="bilinear"``, the 2 x 2 comparison of a GPU's comparison sampler):
each tap compares the four texels around it and weights the results bilinearly, which is
the area of a one-texel square around the tap lying over lit texels.

**World-unit radius** (``radius_m``): the kernel radius in metres of light space, divided
by each cascade's texel size, so a penumbra keeps its width across cascade seams (in
texels it jumps by the ratio of the cascades' texel sizes).

**PCF** (Reeves, Salesin and Cook, "Rendering Antialiased Shadows with Depth Maps",
SIGGRAPH 1987) averages the binary comparison over texels around ``texel(p)``: a box of
(2r + 1)^2 texels, or a Poisson disk of ``taps`` points of radius ``r`` texels (a fixed,
seeded pattern, rotated per pixel when ``rotate=True``). The result is a visibility in
[0, 1] with soft, anti-aliased edges; filtering the comparisons is correct, filtering the
depths would not be (that is what VSM and MSM are for).

Texel coordinates: the light's clip space maps to the map like the camera's to the screen
(``col = (x_ndc + 1)/2 S``, ``row = (1 - y_ndc)/2 S``). Points outside the map are lit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from softrice import parallel, validation
from softrice.parallel import borrow, claim
from softrice.raster import SUBPIXEL

FILTERS = ("hard", "pcf")
KERNELS = ("box", "poisson")
TAPS = ("point", "bilinear")  # one texel per tap, or a 2 x 2 comparison
BIAS_UNITS = ("texels", "metres")
MAX_RADIUS = 32.0  # texels
#: How far (texels) the rasterizer's sub-pixel snapping moves a shadow map's vertices in u
#: and v: the receiver plane is lowered by that much of its gradient.
SNAP = 0.5 / SUBPIXEL
#: The per-pixel functions the kernel calls, inlined into it: called, they made the lookup
#: 1.7x slower (a ``prange`` loop's body got them inlined by LLVM).
_LEAF = {"cache": True, "inline": "always"}


@dataclass(frozen=True)
class Bias:
    """Depth-comparison biases against shadow acne (see the module docstring).

    Parameters
    ----------
    constant : float, optional
        Subtracted from the fragment's window depth, ``>= 0``.
    slope : float, optional
        Slope-scaled bias in texels: ``slope * tan(theta)`` texels of depth, ``>= 0``.
    normal : float, optional
        Normal offset in texels: the lookup point moves ``normal`` texels along the surface
        normal, ``>= 0``.
    receiver_plane : bool, optional
        Compare every texel a tap reads against the receiver's plane at that texel's centre
        (no reach term then).
    normal_grazing : bool, optional
        Scale the normal offset by ``1 - N.L``.
    units : {"texels", "metres"}, optional
        "metres": ``constant``, ``slope`` and ``normal`` are world lengths (the slope bias
        ``slope * tan(theta)`` metres of depth), converted per cascade.

    References
    ----------
    .. [1] L. Williams, "Casting curved shadows on curved surfaces", SIGGRAPH 1978 (the
       shadow map and its bias). https://doi.org/10.1145/965139.807402
    .. [2] D. Holbert, "Normal Offset Shadows", 2011.
    .. [3] J. Isidoro, "Shadow Mapping: GPU-based Tips and Techniques", GDC 2006 (the
       receiver-plane depth bias).

    Examples
    --------
    The defaults are the ones ``softrice render`` uses (``benchmarks/RESULTS.md`` has their
    error against ray-traced truth):

    >>> b = Bias()
    >>> b.constant, b.slope, b.normal, b.receiver_plane, b.normal_grazing, b.units
    (0.0, 1.0, 0.25, False, False, 'texels')

    In metres, one cascade of 0.05 m texels and 20 m of depth sees 0.1 m as 2 texels:

    >>> Bias(1e-2, 0.1, 0.1, units="metres").per_cascade(np.array([0.05]), np.array([20.0]))
    (array([0.0005]), array([2.]), array([2.]))
    """

    constant: float = 0.0
    slope: float = 1.0
    normal: float = 0.25
    receiver_plane: bool = False
    normal_grazing: bool = False
    units: str = "texels"

    def __post_init__(self) -> None:
        for name in ("constant", "slope", "normal"):
            validation.number(getattr(self, name), f"bias {name}", 0.0)
        for name in ("receiver_plane", "normal_grazing"):
            validation.choice(getattr(self, name), f"bias {name}", (False, True))
        validation.choice(self.units, "bias units", BIAS_UNITS)

    def per_cascade(self, texel_world: np.ndarray, depth_range: np.ndarray) -> tuple:
        """(constant in window depth, slope in texels, normal in texels), (C,) each.

        Parameters
        ----------
        texel_world, depth_range : numpy.ndarray
            (C,) each cascade's texel size and depth range (``CascadeSet.stacked()``).

        Returns
        -------
        tuple of numpy.ndarray
            The three biases in the units of the lookup, per cascade.
        """
        texel = np.asarray(texel_world, np.float64)
        ones = np.ones_like(texel)
        if self.units == "texels":
            return self.constant * ones, self.slope * ones, self.normal * ones
        depth = np.asarray(depth_range, np.float64)
        return self.constant / depth, self.slope / texel, self.normal / texel


def poisson_disk(taps: int, seed: int = 0) -> np.ndarray:
    """``taps`` points in the unit disk, at least about ``0.7 / sqrt(taps)`` apart.

    Dart throwing with a seeded generator (same seed, same pattern); the first point is
    the centre so that one tap degenerates to the hard comparison.

    Parameters
    ----------
    taps : int
        Number of points, 1 to 256.
    seed : int, optional
        Seed of ``numpy.random.default_rng``.

    Returns
    -------
    numpy.ndarray
        (taps, 2) float64 points with ``|p| <= 1``, the first at the origin.

    References
    ----------
    .. [1] R. L. Cook, "Stochastic sampling in computer graphics", ACM TOG 5(1), 1986
       (Poisson-disk patterns by dart throwing). https://doi.org/10.1145/7529.8927

    Examples
    --------
    >>> p = poisson_disk(16)
    >>> p.shape, p[0].tolist(), bool(np.all(np.hypot(p[:, 0], p[:, 1]) <= 1.0))
    ((16, 2), [0.0, 0.0], True)
    """
    if not 1 <= taps <= 256:
        raise ValueError(f"taps must be between 1 and 256, got {taps}")
    rng = np.random.default_rng(seed)
    points = [np.zeros(2)]
    spacing = 0.7 / np.sqrt(taps)
    while len(points) < taps:
        for _ in range(1000):
            r, a = np.sqrt(rng.random()), 2 * np.pi * rng.random()
            q = np.array([r * np.cos(a), r * np.sin(a)])
            if min(np.linalg.norm(q - p) for p in points) >= spacing:
                break
        points.append(q)  # the best effort after 1000 darts is accepted
        spacing *= 0.999
    return np.array(points)


def kernel_offsets(filter: str, kernel: str = "box", radius: float = 1.0, taps: int = 16,
                   seed: int = 0) -> np.ndarray:  # fmt: skip
    """The (K, 2) texel offsets a filter samples: (0, 0) for "hard".

    Parameters
    ----------
    filter : {"hard", "pcf"}
        The lookup.
    kernel : {"box", "poisson"}, optional
        PCF's pattern: the ``(2r + 1)**2`` texel grid with ``r = round(radius)``, or
        :func:`poisson_disk` scaled to ``radius``.
    radius : float, optional
        Kernel radius in texels, in [0, 32].
    taps : int, optional
        Number of Poisson taps.
    seed : int, optional
        Seed of the Poisson pattern.

    Returns
    -------
    numpy.ndarray
        (K, 2) float64 offsets (columns, rows) in texels.

    References
    ----------
    .. [1] W. T. Reeves, D. H. Salesin and R. L. Cook, "Rendering antialiased shadows with
       depth maps", SIGGRAPH 1987. https://doi.org/10.1145/37401.37435

    Examples
    --------
    >>> kernel_offsets("hard").tolist()
    [[0.0, 0.0]]
    >>> kernel_offsets("pcf", "box", radius=1.0).shape
    (9, 2)
    """
    validation.choice(filter, "filter", FILTERS)
    if filter == "hard":
        return np.zeros((1, 2))
    validation.choice(kernel, "kernel", KERNELS)
    validation.number(radius, "radius", 0.0, 32.0, unit="texels")
    if kernel == "box":
        r = int(round(radius))
        grid = np.arange(-r, r + 1, dtype=np.float64)
        return np.stack(np.meshgrid(grid, grid), -1).reshape(-1, 2)
    return poisson_disk(taps, seed) * radius


@njit(**_LEAF)
def _texel(m, x, y, z, size):
    """Continuous texel coordinates (col, row) and window depth of a world point."""
    cx = m[0, 0] * x + m[0, 1] * y + m[0, 2] * z + m[0, 3]
    cy = m[1, 0] * x + m[1, 1] * y + m[1, 2] * z + m[1, 3]
    cz = m[2, 0] * x + m[2, 1] * y + m[2, 2] * z + m[2, 3]
    cw = m[3, 0] * x + m[3, 1] * y + m[3, 2] * z + m[3, 3]
    return (cx / cw + 1.0) * 0.5 * size, (1.0 - cy / cw) * 0.5 * size, (cz / cw + 1.0) * 0.5


@njit(**_LEAF)
def _depth_slope(basis, shear, nx, ny, nz):
    """|grad z'| of a surface with world normal n, in light-space depth per unit of x, y.

    With n in light space (z toward the light) the surface is z = -(n_x x + n_y y)/n_z + c;
    light-space depth ``z' = z + s_x x + s_y y`` (s = 0 without a shear) changes by
    ``(s_x - n_x/n_z, s_y - n_y/n_z)`` per unit step; without a shear that is tan(theta).
    """
    lx = basis[0, 0] * nx + basis[0, 1] * ny + basis[0, 2] * nz
    ly = basis[1, 0] * nx + basis[1, 1] * ny + basis[1, 2] * nz
    lz = basis[2, 0] * nx + basis[2, 1] * ny + basis[2, 2] * nz
    lz = max(lz, 1e-6)
    return min(np.sqrt((shear[0] - lx / lz) ** 2 + (shear[1] - ly / lz) ** 2), 100.0)


@njit(**_LEAF)
def _plane_gradient(m, nx, ny, nz, size, limit):
    """Window depth per texel (g_u, g_v) along the map of the plane with normal n.

    Two tangents t of the plane map to (du, dv, dd) through the (affine) light matrix; the
    plane's depth gradient solves ``du g_u + dv g_v = dd`` for both (the 2 x 2 system of
    Isidoro's receiver-plane bias). Gradients steeper than ``limit`` are scaled down to it;
    a plane seen edge-on by the light gets none.
    """
    ax, ay, az = (1.0, 0.0, 0.0) if abs(nx) < 0.6 else (0.0, 1.0, 0.0)
    t1x, t1y, t1z = ny * az - nz * ay, nz * ax - nx * az, nx * ay - ny * ax
    t2x, t2y, t2z = ny * t1z - nz * t1y, nz * t1x - nx * t1z, nx * t1y - ny * t1x
    h = 0.5 * size
    du1 = h * (m[0, 0] * t1x + m[0, 1] * t1y + m[0, 2] * t1z)
    dv1 = -h * (m[1, 0] * t1x + m[1, 1] * t1y + m[1, 2] * t1z)
    dd1 = 0.5 * (m[2, 0] * t1x + m[2, 1] * t1y + m[2, 2] * t1z)
    du2 = h * (m[0, 0] * t2x + m[0, 1] * t2y + m[0, 2] * t2z)
    dv2 = -h * (m[1, 0] * t2x + m[1, 1] * t2y + m[1, 2] * t2z)
    dd2 = 0.5 * (m[2, 0] * t2x + m[2, 1] * t2y + m[2, 2] * t2z)
    det = du1 * dv2 - dv1 * du2
    scale = np.sqrt((t1x**2 + t1y**2 + t1z**2) * (t2x**2 + t2y**2 + t2z**2))
    if abs(det) <= 1e-12 * scale:
        return 0.0, 0.0
    gu = (dd1 * dv2 - dv1 * dd2) / det
    gv = (du1 * dd2 - dd1 * du2) / det
    g = np.sqrt(gu * gu + gv * gv)
    if g > limit:
        gu, gv = gu * limit / g, gv * limit / g
    return gu, gv


@njit(**_LEAF)
def _compare(maps, c, i, j, size, depth):
    """1.0 where texel (i, j) of map c is lit for a receiver at ``depth`` (outside: lit)."""
    if i < 0 or j < 0 or i >= size or j >= size or depth <= maps[c, i, j]:
        return 1.0
    return 0.0


@njit(**_LEAF)
def _tap(maps, c, size, u, v, d, gu, gv, plane, bilinear):
    """The comparison of one tap at continuous texel coordinates (u, v)."""
    if not bilinear:
        i, j = int(np.floor(v)), int(np.floor(u))
        if plane:  # the receiver's plane at the texel's centre, where its depth was sampled
            d = min(d + gu * (j + 0.5 - u) + gv * (i + 0.5 - v), 1.0)  # a GPU clamps depth
        return _compare(maps, c, i, j, size, d)
    x, y = u - 0.5, v - 0.5  # texel centres at whole numbers
    j0, i0 = int(np.floor(x)), int(np.floor(y))
    fx, fy = x - j0, y - i0
    lit = 0.0
    for di in range(2):
        for dj in range(2):
            w = (fx if dj else 1.0 - fx) * (fy if di else 1.0 - fy)
            depth = min(d + gu * (dj - fx) + gv * (di - fy), 1.0) if plane else d
            lit += w * _compare(maps, c, i0 + di, j0 + dj, size, depth)
    return lit


@njit(**parallel.KERNEL)
def _lookup(queue, position, normal, cascade, matrices, maps, texel_world, depth_range,
            to_light, basis, shear, offsets, n_taps, rotate, seed, bias_c, bias_s, bias_n,
            reach_bias, plane, grazing, bilinear, out):  # fmt: skip
    """Every pixel's visibility into ``out``, rows claimed from ``queue`` (``parallel.run``)."""
    position, normal, cascade = borrow(position), borrow(normal), borrow(cascade)
    matrices, maps, texel_world = borrow(matrices), borrow(maps), borrow(texel_world)
    depth_range, to_light, basis = borrow(depth_range), borrow(to_light), borrow(basis)
    shear, offsets, n_taps = borrow(shear), borrow(offsets), borrow(n_taps)
    bias_c, bias_s, bias_n = borrow(bias_c), borrow(bias_s), borrow(bias_n)
    out = borrow(out)
    height, width = cascade.shape
    size = maps.shape[1]
    reach = np.zeros(offsets.shape[0])  # the farthest tap from the centre, in texels
    for c in range(offsets.shape[0]):
        for t in range(n_taps[c]):
            reach[c] = max(reach[c], np.sqrt(offsets[c, t, 0] ** 2 + offsets[c, t, 1] ** 2))
    if not reach_bias or plane:  # the receiver plane follows the surface to every tap
        reach[:] = 0.0
    while True:  # a block is one row of pixels
        row = claim(queue)
        if row >= height:
            return
        for col in range(width):
            c = cascade[row, col]
            if c < 0:
                out[row, col] = np.nan
                continue
            nx, ny, nz = normal[row, col, 0], normal[row, col, 1], normal[row, col, 2]
            cos_t = min(max(nx * to_light[0] + ny * to_light[1] + nz * to_light[2], 0.0), 1.0)
            if cos_t <= 0.0:  # facing away from the light: in its own shadow
                out[row, col] = 0.0
                continue
            k = bias_n[c] * texel_world[c]
            if grazing:
                k *= 1.0 - cos_t
            px = position[row, col, 0] + k * nx
            py = position[row, col, 1] + k * ny
            pz = position[row, col, 2] + k * nz
            u, v, d = _texel(matrices[c], px, py, pz, size)
            slope = _depth_slope(basis, shear, nx, ny, nz)
            # a tap `reach` texels away sees a sloped receiver `reach * slope` texels deeper
            d -= bias_c[c] + (bias_s[c] + reach[c]) * slope * texel_world[c] / depth_range[c]
            gu, gv = 0.0, 0.0
            if plane:
                limit = 100.0 * texel_world[c] / depth_range[c]  # as _depth_slope's clamp
                gu, gv = _plane_gradient(matrices[c], nx, ny, nz, size, limit)
                d -= (abs(gu) + abs(gv)) * SNAP  # the map's vertices were snapped
            ca, sa = 1.0, 0.0
            if rotate:  # a per-pixel rotation of the pattern, hashed from the pixel
                h = (row * 73856093) ^ (col * 19349663) ^ (seed * 83492791)
                angle = (h % 6283) * 0.001
                ca, sa = np.cos(angle), np.sin(angle)
            lit = 0.0
            for t in range(n_taps[c]):
                du = ca * offsets[c, t, 0] - sa * offsets[c, t, 1]
                dv = sa * offsets[c, t, 0] + ca * offsets[c, t, 1]
                d_tap = d + gu * du + gv * dv  # the receiver's plane at the tap (0 if off)
                lit += _tap(maps, c, size, u + du, v + dv, d_tap, gu, gv, plane, bilinear)
            out[row, col] = lit / n_taps[c]


def cascade_offsets(filter: str, kernel: str, radius: float, taps: int, seed: int,
                    texel_world: np.ndarray, radius_m: float | None = None) -> tuple:  # fmt: skip
    """Every cascade's kernel: ((C, K, 2) texel offsets padded with zeros, (C,) tap counts).

    With ``radius_m`` (metres) cascade ``c``'s radius is ``radius_m / texel_world[c]``
    texels, at most :data:`MAX_RADIUS`; otherwise ``radius`` texels in every cascade.

    Parameters
    ----------
    filter, kernel, radius, taps, seed
        As in :func:`kernel_offsets`.
    texel_world : numpy.ndarray
        (C,) texel sizes in metres.
    radius_m : float or None, optional
        The radius in metres of light space (None: ``radius`` in texels).

    Returns
    -------
    tuple of numpy.ndarray
        (C, K, 2) float64 offsets and (C,) int64 tap counts.

    Examples
    --------
    A 0.1 m radius over texels of 0.1 m and 0.05 m: a box of 3 x 3 and one of 5 x 5 taps.

    >>> offsets, counts = cascade_offsets("pcf", "box", 1.0, 16, 0, np.array([0.1, 0.05]),
    ...                                   radius_m=0.1)
    >>> offsets.shape, counts.tolist()
    ((2, 25, 2), [9, 25])
    """
    texel = np.atleast_1d(np.asarray(texel_world, np.float64))
    if radius_m is None:
        radii = np.full(texel.shape, float(radius))
    else:
        radius_m = validation.number(radius_m, "radius_m", 0.0, lo_open=True, unit="metres")
        radii = np.minimum(radius_m / texel, MAX_RADIUS)
    kernels = [kernel_offsets(filter, kernel, r, taps, seed) for r in radii]
    n_taps = np.array([len(k) for k in kernels], np.int64)
    offsets = np.zeros((len(kernels), int(n_taps.max()), 2))
    for c, k in enumerate(kernels):
        offsets[c, : len(k)] = k
    return offsets, n_taps


def shadow_visibility(
    position: np.ndarray,
    normal: np.ndarray,
    cascade: np.ndarray,
    matrices: np.ndarray,
    maps: np.ndarray,
    texel_world: np.ndarray,
    depth_range: np.ndarray,
    light_direction: np.ndarray,
    filter: str = "pcf",
    kernel: str = "poisson",
    radius: float = 1.5,
    taps: int = 16,
    bias: Bias | None = None,
    rotate: bool = True,
    seed: int = 0,
    basis: np.ndarray | None = None,
    shear: tuple[float, float] = (0.0, 0.0),
    reach_bias: bool = True,
    tap: str = "point",
    radius_m: float | None = None,
) -> np.ndarray:
    """Light visibility (H, W) float32 in [0, 1] of G-buffer points; NaN where cascade < 0.

    ``matrices`` (C, 4, 4) world -> light clip per cascade, ``maps`` (C, S, S) their window
    depths, ``texel_world`` (C,) the texel size in world units, ``depth_range`` (C,) the
    world extent of each light frustum along the light (for the slope bias). ``basis``
    (3x3, rows x, y, z of light space, z toward the light) and ``shear`` (s_x, s_y) let the
    slope bias measure the slope in sheared light space; without them it is tan(theta).
    ``reach_bias=False`` does not grow the slope bias by the kernel's reach (a wide kernel
    then brings acne back). ``tap="bilinear"`` makes every tap a
    2 x 2 bilinear comparison; ``radius_m`` gives the PCF radius in metres instead of
    texels (see the module docstring). The light matrices must be affine (orthographic).

    Parameters
    ----------
    position, normal : numpy.ndarray
        (H, W, 3) world positions and unit normals (``GBuffer.position``, ``.normal``).
    cascade : numpy.ndarray
        (H, W) int8 cascade of each pixel, -1 where empty (``CascadeSet.index``).
    matrices, maps, texel_world, depth_range : numpy.ndarray
        Per cascade (see above; ``CascadeSet.stacked()``).
    light_direction : numpy.ndarray
        (3,) the way the light travels (world).
    filter : {"hard", "pcf"}, optional
        The binary comparison at one texel, or its average over a kernel.
    kernel, radius, taps, seed : optional
        The PCF kernel, as in :func:`kernel_offsets`.
    bias : Bias or None, optional
        The biases (None: ``Bias()``).
    rotate : bool, optional
        Rotate the PCF pattern per pixel (turns banding into noise).
    basis, shear : optional
        Light space for the slope bias (see above).
    reach_bias : bool, optional
        Grow the slope bias by the kernel's reach.
    tap : {"point", "bilinear"}, optional
        One comparison per tap, or four weighted bilinearly.
    radius_m : float or None, optional
        PCF radius in metres of light space, converted per cascade (None: ``radius``).

    Returns
    -------
    numpy.ndarray
        (H, W) float32 visibility in [0, 1] (1 = lit), 0 on surfaces facing away from the
        light, NaN where ``cascade < 0``.

    References
    ----------
    .. [1] L. Williams, "Casting curved shadows on curved surfaces", SIGGRAPH 1978.
       https://doi.org/10.1145/965139.807402
    .. [2] W. T. Reeves, D. H. Salesin and R. L. Cook, "Rendering antialiased shadows with
       depth maps", SIGGRAPH 1987. https://doi.org/10.1145/37401.37435

    Examples
    --------
    One cascade whose light clip space is the world (identity matrix), a 2 x 2 map with
    depth 0.5 everywhere and a light travelling down -z. A point at z = 0.8 (window depth
    0.9) lies behind the stored surface, one at z = -0.8 (0.1) in front of it:

    >>> position = np.array([[[0.0, 0.0, 0.8], [0.0, 0.0, -0.8]]])
    >>> normal = np.array([[[0.0, 0.0, 1.0], [0.0, 0.0, 1.0]]])
    >>> vis = shadow_visibility(
    ...     position, normal, np.zeros((1, 2), np.int8), np.eye(4)[None],
    ...     np.full((1, 2, 2), 0.5), np.ones(1), np.ones(1), np.array([0.0, 0.0, -1.0]),
    ...     filter="hard", bias=Bias(0.0, 0.0, 0.0))
    >>> vis.tolist()
    [[0.0, 1.0]]
    """
    bias = Bias() if bias is None else bias
    validation.choice(tap, "tap", TAPS)
    offsets, n_taps = cascade_offsets(filter, kernel, radius, taps, seed, texel_world, radius_m)
    maps = np.ascontiguousarray(maps, dtype=np.float32)
    if maps.ndim != 3 or maps.shape[1] != maps.shape[2]:
        raise ValueError(f"maps must be (C, S, S) square shadow maps, got shape {maps.shape}")
    to_light = -np.asarray(light_direction, dtype=np.float64)
    to_light = to_light / np.linalg.norm(to_light)
    if basis is None:  # any basis with z toward the light gives tan(theta)
        helper = np.eye(3)[int(np.argmin(np.abs(to_light)))]
        x = np.cross(helper, to_light)
        x /= np.linalg.norm(x)
        basis = np.stack([x, np.cross(to_light, x), to_light])
    out = np.empty(cascade.shape, np.float32)
    parallel.run(
        _lookup,
        np.ascontiguousarray(position, np.float32), np.ascontiguousarray(normal, np.float32),
        np.ascontiguousarray(cascade, np.int8), np.ascontiguousarray(matrices, np.float64),
        maps, np.asarray(texel_world, np.float64), np.asarray(depth_range, np.float64),
        to_light, np.ascontiguousarray(basis, np.float64), np.asarray(shear, np.float64),
        offsets, n_taps, rotate and filter != "hard", seed,
        *bias.per_cascade(texel_world, depth_range), reach_bias, bias.receiver_plane,
        bias.normal_grazing, tap == "bilinear", out,
    )  # fmt: skip
    return out
