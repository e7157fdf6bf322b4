"""The scene: triangle meshes, a pinhole camera and a directional light (the sun).

A :class:`Scene` is what every stage of the pipeline reads. Meshes are immutable (their arrays
are read-only), so :meth:`Scene.merged` can concatenate them once into the flat arrays a
rasterizer wants (positions, re-indexed faces, per-face mesh id, normals) and cache the result.

Conventions (see ``docs/design.md``): geometry in float64 metres, right-handed world with y up,
counter-clockwise winding seen from outside means outward-facing, the camera looks down its
view-space -z axis, and ``DirectionalLight.direction`` is the way the light travels (from the
sun toward the scene).

Scenes come from three places: built in (``softrice.scenes.builtin_scene``), built in code
(``Scene(meshes=[Mesh(...)], camera=Camera.look_at(...), light=DirectionalLight(...))``), or
loaded from a TOML scene file or any mesh file trimesh reads by
:func:`softrice.scenes.files.load_scene` (``sr.load_scene``).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from softrice import transforms, validation

DEFAULT_ALBEDO = (0.8, 0.8, 0.8)
DEFAULT_LIGHT_DIRECTION = (-0.4, -1.0, -0.3)
MAX_ANGULAR_DIAMETER = 180.0  # degrees: the sun's disk must be smaller than a hemisphere

_UP_FALLBACK = np.array([0.0, 1.0, 0.0])
_BLOCK = 1 << 15  # faces per block of face_normals' temporaries


# ---------------------------------------------------------------------------------------------
# validation helpers (the generic checks are softrice.validation's)


def _readonly(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


def _vec3(value: ArrayLike, name: str) -> np.ndarray:
    return _readonly(validation.vector3(value, name))


def _unit3(value: ArrayLike, name: str) -> np.ndarray:
    a = validation.vector3(value, name)
    n = float(np.linalg.norm(a))
    if n == 0.0 or not np.isfinite(n):
        raise ValueError(f"{name} must be a non-zero vector, got {value!r}")
    return _readonly(a / n)


def _color(value: ArrayLike, name: str, upper: float | None) -> tuple[float, float, float]:
    a = validation.array(value, name, np.float64, "(3,)")
    hi = math.inf if upper is None else upper
    if a.shape != (3,) or not np.all(np.isfinite(a)) or np.any(a < 0.0) or np.any(a > hi):
        valid = "in [0, 1]" if upper is not None else "finite and >= 0"
        raise ValueError(f"{name} must be 3 numbers {valid} (linear RGB), got {value!r}")
    return (float(a[0]), float(a[1]), float(a[2]))


def _positions(value: ArrayLike, copy: bool = True) -> np.ndarray:
    p = validation.array(value, "positions", np.float64, "(N, 3)") if copy else value
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"positions must have shape (N, 3), got shape {p.shape}")
    if not np.all(np.isfinite(p)):
        raise ValueError("positions must be finite; found NaN or Inf")
    return _readonly(p)


def _faces(value: ArrayLike, n_vertices: int, copy: bool = True) -> np.ndarray:
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError) as e:
        raise ValueError(f"faces must be an integer array of shape (M, 3), got {value!r}") from e
    if raw.ndim != 2 or raw.shape[1] != 3:
        raise ValueError(f"faces must have shape (M, 3) (vertex indices), got shape {raw.shape}")
    integral = np.issubdtype(raw.dtype, np.integer)
    if not integral and np.issubdtype(raw.dtype, np.floating):
        integral = bool(np.all(np.isfinite(raw)) and np.all(raw == np.round(raw)))
    if not integral or raw.dtype == bool:
        raise ValueError(f"faces must hold integer vertex indices, got dtype {raw.dtype}")
    f = raw.astype(np.int64, copy=copy)
    if f.size and (f.min() < 0 or f.max() >= n_vertices):
        bad = int(f.min()) if f.min() < 0 else int(f.max())
        raise ValueError(
            f"faces must index vertices 0..{n_vertices - 1} (there are {n_vertices} positions), "
            f"found index {bad}"
        )
    return _readonly(f)


def _normals(value: ArrayLike, n_vertices: int, copy: bool = True) -> np.ndarray:
    n = validation.array(value, "normals", np.float64, f"({n_vertices}, 3)") if copy else value
    if n.shape != (n_vertices, 3):
        raise ValueError(
            f"normals must have shape ({n_vertices}, 3), one per position, got {n.shape}"
        )
    length = np.linalg.norm(n, axis=1)
    if not np.all(np.isfinite(length)) or np.any(length < 1e-12):
        raise ValueError("normals must be finite and non-zero (they are normalised)")
    return _readonly(np.divide(n, length[:, None], out=None if copy else n))


# ---------------------------------------------------------------------------------------------
# geometry helpers


def _normalize_rows(v: np.ndarray) -> np.ndarray:
    """Unit rows of ``v``; zero rows become +y (degenerate triangles, unused vertices)."""
    length = np.linalg.norm(v, axis=1)
    out = np.empty_like(v)
    ok = length > 0.0
    out[ok] = v[ok] / length[ok, None]
    out[~ok] = _UP_FALLBACK
    return out


def face_normals(positions: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Unit geometric normals (M, 3) ``(b - a) x (c - a)``: outward for CCW-from-outside faces.

    Zero-area triangles get +y.
    """
    out = np.empty((len(faces), 3))
    for start in range(0, len(faces), _BLOCK):  # in blocks: small temporaries, same rows
        block = faces[start : start + _BLOCK]
        a, b, c = (positions[block[:, k]] for k in range(3))
        out[start : start + _BLOCK] = _normalize_rows(np.cross(b - a, c - a))
    return out


def area_weighted_normals(positions: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Per-vertex unit normals (N, 3): the area-weighted mean of the adjacent face normals.

    The cross product of two edges is twice the area times the unit normal, so summing the raw
    cross products weights each face by its area. Vertices no face uses get +y.
    """
    a, b, c = (positions[faces[:, k]] for k in range(3))
    cross = np.cross(b - a, c - a)
    n = len(positions)
    acc = np.zeros((n, 3))
    for k in range(3):
        idx = faces[:, k]
        for axis in range(3):
            acc[:, axis] += np.bincount(idx, weights=cross[:, axis], minlength=n)
    return _normalize_rows(acc)


def transform_matrix(
    translate: ArrayLike = (0.0, 0.0, 0.0),
    rotate: ArrayLike = (0.0, 0.0, 0.0),
    scale: float | ArrayLike = 1.0,
) -> np.ndarray:
    """Affine 4x4 ``T @ Rz @ Ry @ Rx @ S``: scale, rotate (degrees about x, y, z), translate."""
    t = _vec3(translate, "translate")
    r = np.radians(_vec3(rotate, "rotate"))
    s_arr = validation.array(scale, "scale", np.float64, "() or (3,)")
    if s_arr.shape == ():
        s_arr = np.full(3, float(s_arr))
    if s_arr.shape != (3,) or not np.all(np.isfinite(s_arr)) or np.any(s_arr == 0.0):
        raise ValueError(f"scale must be one or 3 finite non-zero numbers, got {scale!r}")
    m = np.eye(4)
    m[:3, :3] = _rotation_z(r[2]) @ _rotation_y(r[1]) @ _rotation_x(r[0]) @ np.diag(s_arr)
    m[:3, 3] = t
    return m


def _rotation_x(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _rotation_y(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _rotation_z(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _affine(matrix: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    m = validation.array(matrix, "matrix", np.float64, "(4, 4)")
    if m.shape != (4, 4) or not np.all(np.isfinite(m)):
        raise ValueError(f"matrix must be a finite 4x4 array, got shape {m.shape}")
    if not np.array_equal(m[3], [0.0, 0.0, 0.0, 1.0]):
        raise ValueError(f"matrix must be affine (last row 0, 0, 0, 1), got last row {m[3]}")
    linear = m[:3, :3]
    if abs(np.linalg.det(linear)) < 1e-300:
        raise ValueError("matrix must be invertible (its 3x3 part is singular)")
    return linear, m[:3, 3]


# ---------------------------------------------------------------------------------------------
# scene objects


@dataclass(frozen=True, eq=False, repr=False)
class Mesh:
    """An indexed triangle mesh with one albedo.

    ``positions`` (N, 3) float64 and ``faces`` (M, 3) int64 are validated copies, read-only
    (the batcher's meshes hold read-only views into one buffer instead, see
    :meth:`~softrice.scenes.batching.MaterialBatcher.meshes`).
    ``normals`` (N, 3) are optional unit vertex normals for smooth shading; ``None`` means flat
    shading with the face normals. Faces wind counter-clockwise seen from outside.
    """

    positions: np.ndarray
    faces: np.ndarray
    albedo: tuple[float, float, float] = DEFAULT_ALBEDO
    normals: np.ndarray | None = None
    name: str = ""

    def __post_init__(self) -> None:
        self._validate(copy=True)

    def _validate(self, copy: bool) -> None:
        """Check the fields and make the arrays read-only copies (views when not ``copy``)."""
        p = _positions(self.positions, copy)
        object.__setattr__(self, "positions", p)
        object.__setattr__(self, "faces", _faces(self.faces, len(p), copy))
        object.__setattr__(self, "albedo", _color(self.albedo, "albedo", upper=1.0))
        if self.normals is not None:
            object.__setattr__(self, "normals", _normals(self.normals, len(p), copy))
        if not isinstance(self.name, str):
            raise ValueError(f"name must be a string, got {self.name!r}")

    @classmethod
    def _adopt(
        cls,
        positions: np.ndarray,
        faces: np.ndarray,
        albedo: ArrayLike,
        normals: np.ndarray | None,
        name: str,
    ) -> Mesh:
        """A mesh that owns fresh float64 ``positions``/``normals`` and int64 ``faces``.

        The same checks as the constructor, without its copies: the arrays (which may be
        views into one buffer of several meshes, see :func:`merge_meshes`) become read-only
        and the normals are normalised in place. Only for arrays nobody else writes.
        """
        mesh = cls.__new__(cls)
        fields = {"positions": positions, "faces": faces, "albedo": albedo, "normals": normals}
        for key, value in {**fields, "name": name}.items():
            object.__setattr__(mesh, key, value)
        mesh._validate(copy=False)
        return mesh

    @property
    def smooth(self) -> bool:
        """True when the mesh carries vertex normals (smooth shading)."""
        return self.normals is not None

    @property
    def triangle_count(self) -> int:
        return len(self.faces)

    def transformed(self, matrix: ArrayLike) -> Mesh:
        """A new mesh with positions mapped by the affine 4x4 ``matrix``.

        Normals map by the inverse transpose and are renormalised. A mirroring matrix (negative
        determinant) would turn the mesh inside out, so the winding is reversed to stay outward.
        """
        linear, offset = _affine(matrix)
        positions = self.positions @ linear.T + offset
        normals = None
        if self.normals is not None:
            normals = self.normals @ np.linalg.inv(linear)  # rows: (inv(A).T @ n).T
        faces = self.faces[:, ::-1] if np.linalg.det(linear) < 0.0 else self.faces
        return Mesh(positions, faces, self.albedo, normals, self.name)

    def with_smooth_normals(self) -> Mesh:
        """This mesh with area-weighted vertex normals (smooth shading)."""
        normals = area_weighted_normals(self.positions, self.faces)
        return Mesh(self.positions, self.faces, self.albedo, normals, self.name)

    def without_normals(self) -> Mesh:
        """This mesh without vertex normals (flat shading)."""
        return Mesh(self.positions, self.faces, self.albedo, None, self.name)

    def __repr__(self) -> str:
        return (
            f"Mesh(name={self.name!r}, vertices={len(self.positions)}, "
            f"triangles={len(self.faces)}, albedo={self.albedo}, smooth={self.smooth})"
        )


@dataclass(frozen=True, eq=False)
class Camera:
    """A pinhole camera at ``eye`` looking at ``target``; ``fov_y`` is vertical, in degrees.

    ``aspect`` is width / height; renderers use :meth:`projection_for` with their image's.
    """

    eye: np.ndarray
    target: np.ndarray
    up: np.ndarray = field(default_factory=lambda: np.array([0.0, 1.0, 0.0]))
    fov_y: float = 60.0
    near: float = 0.1
    far: float = 100.0
    aspect: float = 16.0 / 9.0

    def __post_init__(self) -> None:
        for name in ("eye", "target", "up"):
            object.__setattr__(self, name, _vec3(getattr(self, name), name))
        for name in ("fov_y", "near", "far", "aspect"):
            object.__setattr__(self, name, validation.number(getattr(self, name), name))
        transforms.look_at(self.eye, self.target, self.up)  # eye != target, up not parallel
        transforms.perspective(self.fov_y, self.aspect, self.near, self.far)  # ranges

    @classmethod
    def look_at(
        cls,
        eye: ArrayLike,
        target: ArrayLike,
        up: ArrayLike = (0.0, 1.0, 0.0),
        fov_y: float = 60.0,
        near: float = 0.1,
        far: float = 100.0,
        aspect: float = 16.0 / 9.0,
    ) -> Camera:
        """A camera at ``eye`` looking at ``target`` (the design's spelling of the constructor)."""
        return cls(eye, target, up, fov_y, near, far, aspect)

    @property
    def position(self) -> np.ndarray:
        """The eye point (3,)."""
        return self.eye

    @property
    def forward(self) -> np.ndarray:
        """Unit viewing direction (3,): view space -z in world coordinates."""
        d = self.target - self.eye
        return d / np.linalg.norm(d)

    @property
    def view(self) -> np.ndarray:
        """World -> view 4x4 (``transforms.look_at``)."""
        return transforms.look_at(self.eye, self.target, self.up)

    @property
    def projection(self) -> np.ndarray:
        """View -> clip 4x4 OpenGL perspective with ``self.aspect``."""
        return self.projection_for(self.aspect)

    def projection_for(self, aspect: float) -> np.ndarray:
        """View -> clip 4x4 OpenGL perspective for an image of width / height ``aspect``."""
        return transforms.perspective(
            self.fov_y, validation.number(aspect, "aspect"), self.near, self.far
        )

    def view_projection(self, aspect: float | None = None) -> np.ndarray:
        """World -> clip 4x4 ``projection @ view`` (``aspect`` defaults to ``self.aspect``)."""
        return self.projection_for(self.aspect if aspect is None else aspect) @ self.view

    def with_aspect(self, aspect: float) -> Camera:
        """A copy with another aspect ratio."""
        return Camera(self.eye, self.target, self.up, self.fov_y, self.near, self.far, aspect)


@dataclass(frozen=True, eq=False)
class DirectionalLight:
    """The sun: parallel light travelling along the unit vector ``direction``.

    ``color`` is linear RGB (>= 0) and ``intensity`` scales it; the irradiance on a surface
    with unit normal ``n`` is ``color * intensity * max(0, n . to_light)``.

    ``angular_diameter`` is the apparent size of the sun's disk in degrees, in
    ``[0, MAX_ANGULAR_DIAMETER)``: 0 (the default) is a point at infinity with hard shadows,
    the real sun is about 0.53. The rasterized techniques ignore it; the soft-shadow truth
    (:func:`softrice.reference.soft_visibility`) integrates over the disk it spans.

    Examples
    --------
    >>> DirectionalLight((0.0, -1.0, 0.0), angular_diameter=0.53).angular_diameter
    0.53
    """

    direction: np.ndarray
    color: tuple[float, float, float] = (1.0, 1.0, 1.0)
    intensity: float = 1.0
    angular_diameter: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "direction", _unit3(self.direction, "direction"))
        object.__setattr__(self, "color", _color(self.color, "color", upper=None))
        intensity = validation.number(self.intensity, "intensity", 0.0)
        object.__setattr__(self, "intensity", intensity)
        diameter = validation.number(
            self.angular_diameter, "angular_diameter", 0.0, MAX_ANGULAR_DIAMETER, hi_open=True,
            unit="degrees", what="0 = a hard sun, the real sun ~0.53",
        )  # fmt: skip
        object.__setattr__(self, "angular_diameter", diameter)

    @property
    def to_light(self) -> np.ndarray:
        """Unit vector from a surface toward the sun (``-direction``), the L of N.L."""
        return -self.direction


@dataclass(frozen=True, eq=False)
class MergedGeometry:
    """All meshes of a scene as one triangle soup (read-only arrays).

    ``faces`` index the concatenated ``positions``; ``face_mesh[i]`` says which mesh face ``i``
    came from, so ``albedo[face_mesh]`` is the per-face albedo. ``face_normals`` are geometric
    (from the winding); ``vertex_normals`` are the mesh's own normals, or area-weighted face
    normals for flat meshes, and ``smooth`` marks the faces whose mesh gave normals.
    """

    positions: np.ndarray  # (N, 3) float64
    faces: np.ndarray  # (M, 3) int64
    face_mesh: np.ndarray  # (M,) int32
    albedo: np.ndarray  # (K, 3) float32, one row per mesh
    face_normals: np.ndarray  # (M, 3) float64, unit
    vertex_normals: np.ndarray  # (N, 3) float64, unit
    smooth: np.ndarray  # (M,) bool

    @property
    def triangle_count(self) -> int:
        return len(self.faces)


def merge_meshes(meshes: Sequence[Mesh]) -> MergedGeometry:
    """Concatenate meshes into one :class:`MergedGeometry` (faces re-indexed).

    Meshes whose arrays lie back to back in one read-only buffer (as
    :class:`~softrice.scenes.batching.MaterialBatcher` makes them) share it with the merged
    geometry instead of being copied.
    """
    counts = np.array([len(m.positions) for m in meshes], dtype=np.int64)
    offsets = np.concatenate([[0], np.cumsum(counts)[:-1]])
    face_counts = [len(m.faces) for m in meshes]
    positions = _joined([m.positions for m in meshes])
    faces = np.empty((sum(face_counts), 3), dtype=np.int64)
    start = 0
    for m, o in zip(meshes, offsets, strict=True):
        np.add(m.faces, o, out=faces[start : start + len(m.faces)])
        start += len(m.faces)
    vertex_normals = [
        m.normals if m.normals is not None else area_weighted_normals(m.positions, m.faces)
        for m in meshes
    ]
    fields = {
        "positions": positions,
        "faces": faces,
        "face_mesh": np.repeat(np.arange(len(meshes), dtype=np.int32), face_counts),
        "albedo": np.array([m.albedo for m in meshes], dtype=np.float32).reshape(-1, 3),
        "face_normals": face_normals(positions, faces),
        "vertex_normals": _joined(vertex_normals),
        "smooth": np.repeat(np.array([m.smooth for m in meshes], dtype=bool), face_counts),
    }
    return MergedGeometry(**{k: _readonly(np.ascontiguousarray(v)) for k, v in fields.items()})


def _joined(arrays: Sequence[np.ndarray]) -> np.ndarray:
    """``np.concatenate(arrays)`` as (-1, 3); their buffer itself when they tile a read-only one.

    Sharing is safe only for a base nobody can write, so a writable base is always copied.
    """
    base = arrays[0].base
    address = base.ctypes.data if isinstance(base, np.ndarray) else None
    for a in arrays:
        if a.base is not base or a.ctypes.data != address or not a.flags.c_contiguous:
            break
        address += a.nbytes
    else:
        if (
            not base.flags.writeable
            and base.flags.c_contiguous
            and base.dtype == arrays[0].dtype
            and address == base.ctypes.data + base.nbytes
        ):
            return base.reshape(-1, 3)
    return np.concatenate(arrays).reshape(-1, 3)


@dataclass(frozen=True, eq=False)
class Scene:
    """Meshes lit by one directional light, seen by one camera.

    Use ``dataclasses.replace(scene, camera=...)`` for a variant; :meth:`merged` is cached.
    """

    meshes: tuple[Mesh, ...]
    camera: Camera
    light: DirectionalLight
    name: str = ""
    keyframes: tuple[Camera, ...] = ()  # a camera path (softrice.motion), e.g. from TOML
    _merged: MergedGeometry | None = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        meshes = tuple(self.meshes) if isinstance(self.meshes, Iterable) else None
        if not meshes or not all(isinstance(m, Mesh) for m in meshes):
            raise ValueError(f"meshes must be a non-empty sequence of Mesh, got {self.meshes!r}")
        object.__setattr__(self, "meshes", meshes)
        if not isinstance(self.camera, Camera):
            raise ValueError(f"camera must be a Camera, got {type(self.camera).__name__}")
        if not isinstance(self.light, DirectionalLight):
            raise ValueError(f"light must be a DirectionalLight, got {type(self.light).__name__}")
        if not isinstance(self.name, str):
            raise ValueError(f"name must be a string, got {self.name!r}")
        keys = tuple(self.keyframes) if isinstance(self.keyframes, Iterable) else None
        if keys is None or not all(isinstance(c, Camera) for c in keys):
            raise ValueError(f"keyframes must be a sequence of Camera, got {self.keyframes!r}")
        object.__setattr__(self, "keyframes", keys)

    def merged(self) -> MergedGeometry:
        """All meshes as one set of arrays (computed once, then cached)."""
        if self._merged is None:
            object.__setattr__(self, "_merged", merge_meshes(self.meshes))
        return self._merged

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Axis-aligned bounding box (min xyz, max xyz) of all vertices."""
        p = self.merged().positions
        if len(p) == 0:
            raise ValueError("the scene has no vertices, so it has no bounds")
        return p.min(axis=0), p.max(axis=0)

    @property
    def triangle_count(self) -> int:
        return sum(len(m.faces) for m in self.meshes)

    def __repr__(self) -> str:
        return (
            f"Scene(name={self.name!r}, meshes={len(self.meshes)}, "
            f"triangles={self.triangle_count}, camera={self.camera!r}, light={self.light!r})"
        )


def default_light() -> DirectionalLight:
    """The default sun: inclined, travelling along (-0.4, -1.0, -0.3), white."""
    return DirectionalLight(direction=DEFAULT_LIGHT_DIRECTION)


def framing_camera(
    bounds_min: ArrayLike,
    bounds_max: ArrayLike,
    *,
    fov_y: float = 40.0,
    aspect: float = 16.0 / 9.0,
    view_from: ArrayLike = (0.8, 0.55, 1.4),
    far_bounds: tuple[ArrayLike, ArrayLike] | None = None,
) -> Camera:
    """A camera that sees the whole box ``[bounds_min, bounds_max]`` from the ``view_from`` side.

    The box's bounding sphere fits the narrower field of view. ``far`` reaches the farthest
    corner of ``far_bounds`` (default: the same box), ``near`` is set in front of the sphere.
    """
    lo, hi = _vec3(bounds_min, "bounds_min"), _vec3(bounds_max, "bounds_max")
    center = (lo + hi) / 2.0
    radius = max(float(np.linalg.norm(hi - lo)) / 2.0, 1e-3)
    half_y = math.radians(fov_y) / 2.0
    half = min(half_y, math.atan(math.tan(half_y) * aspect))
    distance = 1.05 * radius / math.sin(half)
    eye = center + distance * _unit3(view_from, "view_from")
    far_lo, far_hi = (lo, hi) if far_bounds is None else map(np.asarray, far_bounds)
    corners = np.array(
        [
            [x, y, z]
            for x in (far_lo[0], far_hi[0])
            for y in (far_lo[1], far_hi[1])
            for z in (far_lo[2], far_hi[2])
        ]
    )
    far = 1.05 * float(np.max(np.linalg.norm(corners - eye, axis=1)))
    near = max((distance - radius) * 0.25, far * 1e-4)
    return Camera(eye, center, (0.0, 1.0, 0.0), fov_y, near, far, aspect)


def __getattr__(name: str) -> object:
    """The loaders' old home: ``softrice.scene.load_scene`` is ``softrice.scenes.files``'."""
    if name in ("load_scene", "read_mesh", "MESH_FORMATS"):
        from softrice.scenes import files

        return getattr(files, name)
    raise AttributeError(f"module 'softrice.scene' has no attribute {name!r}")
