"""Camera and light transforms: look-at, perspective, orthographic, frustum corners.

All matrices are float64 4x4 and act on column vectors (``clip = P @ V @ [x, y, z, 1]``).
Conventions (see the design): right-handed world with y up, view space looks down -z,
OpenGL clip space with z_ndc in [-1, 1]; window depth is ``(z_ndc + 1) / 2``.

The formulas are the classic ``gluLookAt`` / ``gluPerspective`` / ``glOrtho`` ones.
Lesson 01 and 02 use them to place the camera.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from softrice import validation


def _unit(v: np.ndarray, name: str) -> np.ndarray:
    n = float(np.linalg.norm(v))
    if not np.isfinite(n) or n == 0.0:
        raise ValueError(f"{name} must be a finite, non-zero vector, got {v.tolist()}")
    return v / n


def look_at(eye: ArrayLike, target: ArrayLike, up: ArrayLike = (0.0, 1.0, 0.0)) -> np.ndarray:
    """View matrix of a camera at ``eye`` looking at ``target`` (view space looks down -z).

    The rows of the rotation are the camera's right, true up and backward axes in world
    coordinates; the translation moves ``eye`` to the origin.

    Parameters
    ----------
    eye, target : array_like
        (3,) world positions of the camera and of the point it looks at (distinct).
    up : array_like, optional
        (3,) the world direction that should appear up, not parallel to ``target - eye``.

    Returns
    -------
    numpy.ndarray
        (4, 4) float64 world -> view matrix.

    References
    ----------
    .. [1] ``gluLookAt``, OpenGL 2.1 reference pages.
       https://registry.khronos.org/OpenGL-Refpages/gl2.1/xhtml/gluLookAt.xml

    Examples
    --------
    A camera at z = 5 looking at the origin sees it 5 m ahead, on view-space -z:

    >>> (look_at((0, 0, 5), (0, 0, 0)) @ [0, 0, 0, 1]).tolist()
    [0.0, 0.0, -5.0, 1.0]
    """
    eye = validation.vector3(eye, "eye")
    target = validation.vector3(target, "target")
    up = validation.vector3(up, "up")
    forward = _unit(target - eye, "target - eye")
    right = np.cross(forward, up)
    if np.linalg.norm(right) < 1e-12 * max(1.0, np.linalg.norm(up)):
        raise ValueError("up must not be parallel to the viewing direction (target - eye)")
    right = _unit(right, "right")
    true_up = np.cross(right, forward)
    view = np.eye(4)
    view[0, :3] = right
    view[1, :3] = true_up
    view[2, :3] = -forward
    view[:3, 3] = -view[:3, :3] @ eye
    return view


def perspective(fov_y: float, aspect: float, near: float, far: float) -> np.ndarray:
    """OpenGL perspective projection: view space -> clip space, ``z_ndc`` in [-1, 1].

    Parameters
    ----------
    fov_y : float
        Vertical field of view in degrees, in (0, 180).
    aspect : float
        Width over height of the image, ``> 0``.
    near, far : float
        Distances of the clip planes along the view axis, ``0 < near < far``.

    Returns
    -------
    numpy.ndarray
        (4, 4) float64 projection; ``w_clip`` is the view depth.

    References
    ----------
    .. [1] ``gluPerspective``, OpenGL 2.1 reference pages.
       https://registry.khronos.org/OpenGL-Refpages/gl2.1/xhtml/gluPerspective.xml

    Examples
    --------
    Points on the near and far planes land on ``z_ndc = -1`` and ``+1``:

    >>> p = perspective(90.0, 1.0, 1.0, 10.0)
    >>> [round(float(c[2] / c[3]), 12) for c in (p @ [0, 0, -1, 1], p @ [0, 0, -10, 1])]
    [-1.0, 1.0]
    """
    if not (0.0 < fov_y < 180.0):
        raise ValueError(f"fov_y must be in (0, 180) degrees, got {fov_y}")
    if not (aspect > 0.0 and np.isfinite(aspect)):
        raise ValueError(f"aspect must be positive and finite, got {aspect}")
    if not (0.0 < near < far and np.isfinite(far)):
        raise ValueError(f"need 0 < near < far < inf, got near={near}, far={far}")
    f = 1.0 / np.tan(np.radians(fov_y) / 2.0)
    p = np.zeros((4, 4))
    p[0, 0] = f / aspect
    p[1, 1] = f
    p[2, 2] = (far + near) / (near - far)
    p[2, 3] = 2.0 * far * near / (near - far)
    p[3, 2] = -1.0
    return p


def orthographic(
    left: float, right: float, bottom: float, top: float, near: float, far: float
) -> np.ndarray:
    """OpenGL orthographic projection of the view-space box [l, r] x [b, t] x [-far, -near].

    Parameters
    ----------
    left, right, bottom, top : float
        The box's x and y range in view space, ``right > left``, ``top > bottom``.
    near, far : float
        Distances of the clip planes along the view axis (-z), ``far > near``.

    Returns
    -------
    numpy.ndarray
        (4, 4) float64 affine projection onto the cube [-1, 1]^3 (``w_clip = 1``).

    References
    ----------
    .. [1] ``glOrtho``, OpenGL 2.1 reference pages.
       https://registry.khronos.org/OpenGL-Refpages/gl2.1/xhtml/glOrtho.xml

    Examples
    --------
    The box corner (right, top, far) maps to (1, 1, 1):

    >>> (orthographic(-2, 2, -1, 1, 1, 3) @ [2, 1, -3, 1]).tolist()
    [1.0, 1.0, 1.0, 1.0]
    """
    if not (right > left and top > bottom and far > near):
        raise ValueError(
            "orthographic needs right > left, top > bottom and far > near, got "
            f"{(left, right, bottom, top, near, far)}"
        )
    p = np.eye(4)
    p[0, 0] = 2.0 / (right - left)
    p[1, 1] = 2.0 / (top - bottom)
    p[2, 2] = -2.0 / (far - near)
    p[0, 3] = -(right + left) / (right - left)
    p[1, 3] = -(top + bottom) / (top - bottom)
    p[2, 3] = -(far + near) / (far - near)
    return p


#: Rows per block of :func:`affine_rows`: a (16385, 3) by (3, 4) product stays under
#: OpenBLAS's threading threshold (``m n k <= 262144``), so it runs on the calling thread.
BLOCK_ROWS = 16384


def affine_rows(points: np.ndarray, linear: np.ndarray, offset: np.ndarray) -> np.ndarray:
    """``points @ linear.T + offset`` for (N, 3) float64 points, in blocks of rows.

    Row for row the same arithmetic (and the same bits) as the one product; the blocks
    keep OpenBLAS on the calling thread. Its worker threads spin while they wait, so when
    other processes keep the cores busy a threaded product of a G-buffer's million points
    takes many times as long as a serial one (``benchmarks/affine_rows.py``).

    Parameters
    ----------
    points : numpy.ndarray
        (N, 3) float64 points.
    linear : numpy.ndarray
        (R, 3) float64 matrix.
    offset : numpy.ndarray
        (R,) float64 translation.

    Returns
    -------
    numpy.ndarray
        (N, R) float64.

    Examples
    --------
    >>> affine_rows(np.array([[1.0, 2.0, 3.0]]), 2 * np.eye(3), np.array([0.0, 0.0, 1.0]))
    array([[2., 4., 7.]])
    """
    linear_t, offset = np.asarray(linear).T, np.asarray(offset)
    n = len(points)
    out = np.empty((n, linear_t.shape[1]))
    bounds = [*range(0, n, BLOCK_ROWS), n]
    if len(bounds) > 2 and bounds[-1] - bounds[-2] == 1:
        del bounds[-2]  # NumPy multiplies a single row another way (gemv): no 1-row block
    for start, stop in zip(bounds[:-1], bounds[1:], strict=True):
        np.add(points[start:stop] @ linear_t, offset, out=out[start:stop])
    return out


def to_clip(positions: ArrayLike, matrix: np.ndarray) -> np.ndarray:
    """Homogeneous clip coordinates (N, 4) of world positions (N, 3) under ``matrix``.

    Parameters
    ----------
    positions : array_like
        (N, 3) world positions.
    matrix : numpy.ndarray
        (4, 4) world -> clip matrix, e.g. ``projection @ view``.

    Returns
    -------
    numpy.ndarray
        (N, 4) float64 ``matrix @ (x, y, z, 1)`` per row, the input of ``rasterize``.

    Examples
    --------
    >>> to_clip([[0.0, 0.0, -10.0]], perspective(90.0, 1.0, 1.0, 10.0)).round(9).tolist()
    [[0.0, 0.0, 10.0, 10.0]]
    """
    p = np.asarray(positions, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"positions must have shape (N, 3), got {p.shape}")
    m = np.asarray(matrix, dtype=np.float64)
    if m.shape != (4, 4):
        raise ValueError(f"matrix must be 4x4, got {m.shape}")
    return affine_rows(p, m[:, :3], m[:, 3])


def frustum_corners(view_projection: np.ndarray) -> np.ndarray:
    """The 8 world-space corners (8, 3) of the frustum of ``projection @ view``.

    Order: near plane then far plane, each (-x,-y), (+x,-y), (+x,+y), (-x,+y) in NDC.

    Parameters
    ----------
    view_projection : numpy.ndarray
        (4, 4) world -> clip matrix (invertible).

    Returns
    -------
    numpy.ndarray
        (8, 3) float64 world positions of the NDC cube's corners.

    Examples
    --------
    An orthographic box seen by a camera at the origin looking down -z:

    >>> frustum_corners(orthographic(-1, 1, -1, 1, 1, 3))[[0, 4]].round(12).tolist()
    [[-1.0, -1.0, -1.0], [-1.0, -1.0, -3.0]]
    """
    inv = np.linalg.inv(np.asarray(view_projection, dtype=np.float64))
    ndc = np.array(
        [[x, y, z, 1.0] for z in (-1.0, 1.0) for x, y in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
    )
    world = ndc @ inv.T
    return world[:, :3] / world[:, 3:4]


def window_to_clip(xy: ArrayLike, width: int, height: int, z: ArrayLike = 0.0) -> np.ndarray:
    """Clip coordinates (N, 4) of window positions ``xy`` (N, 2) in pixels, y down, w = 1.

    The inverse of the viewport mapping the rasterizer applies:
    ``x_ndc = 2 x / W - 1``, ``y_ndc = 1 - 2 y / H``, ``z_ndc = z``. Pixel (row i, column j)
    covers ``[j, j + 1) x [i, i + 1)``, so its centre is ``(j + 0.5, i + 0.5)``. Lets a
    lesson or a test place triangles directly in pixels (lesson 01).

    Parameters
    ----------
    xy : array_like
        ``(N, 2)`` window positions in pixels, y pointing down.
    width, height : int
        The window size in pixels.
    z : array_like, optional
        NDC depth in [-1, 1] per position (or one for all), default 0.

    Returns
    -------
    numpy.ndarray
        float64 ``(N, 4)`` clip coordinates with w = 1.

    Examples
    --------
    >>> window_to_clip([[0.0, 0.0], [4.0, 2.0]], 4, 2).tolist()
    [[-1.0, 1.0, 0.0, 1.0], [1.0, -1.0, 0.0, 1.0]]
    """
    p = np.asarray(xy, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 2:
        raise ValueError(f"xy must be window positions of shape (N, 2), got shape {p.shape}")
    if width < 1 or height < 1:
        raise ValueError(f"width and height must be >= 1 pixel, got {width} x {height}")
    x_ndc = 2.0 * p[:, 0] / width - 1.0
    y_ndc = 1.0 - 2.0 * p[:, 1] / height
    z_ndc = np.broadcast_to(np.asarray(z, dtype=np.float64), x_ndc.shape)
    return np.stack([x_ndc, y_ndc, z_ndc, np.ones_like(x_ndc)], axis=1)
