"""Instancing for procedural scenes: many transformed copies of small meshes, one mesh per material.

A procedural scene such as the sushi bar places thousands of plates, cups and stools. Giving
each its own :class:`~softrice.scene.Mesh` would make thousands of tiny meshes; instead a
:class:`MaterialBatcher` collects the copies per material (name and albedo) and emits one mesh
per material. The transforms are applied to all copies of a template at once with NumPy, and
normals by the inverse transpose, so a scene of a few hundred thousand triangles costs a few
array operations per template and material. The sushi bar (``sushi_bar.py``) is built this
way.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from softrice.scene import Mesh, area_weighted_normals


def poses(
    translate: ArrayLike,
    yaw: ArrayLike = 0.0,
    scale: ArrayLike = 1.0,
) -> np.ndarray:
    """(K, 4, 4) affine matrices ``T @ Ry(yaw) @ S`` for K instances.

    ``translate`` is (K, 3); ``yaw`` (degrees about +y) broadcasts to (K,); ``scale`` is one
    number, 3 per-axis numbers, (K, 1) or (K, 3).

    Parameters
    ----------
    translate : array_like
        (K, 3) positions in metres.
    yaw : array_like, optional
        Rotation about +y in degrees (counter-clockwise seen from above), one or K.
    scale : array_like, optional
        Scale factors, as above.

    Returns
    -------
    numpy.ndarray
        (K, 4, 4) float64 affine matrices.

    Examples
    --------
    Scale 2, turn 90 degrees (x onto -z), then move to (1, 2, 3): the point (1, 0, 0)
    lands at (1, 2, 3 - 2):

    >>> (poses([[1.0, 2.0, 3.0]], yaw=90.0, scale=2.0)[0] @ [1, 0, 0, 1]).round(12).tolist()
    [1.0, 2.0, 1.0, 1.0]
    """
    t = np.atleast_2d(np.asarray(translate, dtype=np.float64))
    k = len(t)
    a = np.radians(np.broadcast_to(np.asarray(yaw, dtype=np.float64), (k,)))
    s = np.broadcast_to(np.asarray(scale, dtype=np.float64), (k, 3))
    c, n = np.cos(a), np.sin(a)
    m = np.zeros((k, 4, 4))
    m[:, 0, 0], m[:, 0, 2] = c * s[:, 0], n * s[:, 2]
    m[:, 1, 1] = s[:, 1]
    m[:, 2, 0], m[:, 2, 2] = -n * s[:, 0], c * s[:, 2]
    m[:, :3, 3] = t
    m[:, 3, 3] = 1.0
    return m


class MaterialBatcher:
    """Collects transformed copies of template meshes and emits one :class:`Mesh` per material.

    Examples
    --------
    Two boxes and one sphere of the same material become one mesh:

    >>> from softrice.scenes.primitives import box, sphere
    >>> batch = MaterialBatcher()
    >>> batch.add("clay", (0.6, 0.4, 0.3), box(1.0), poses([[0, 0, 0], [3, 0, 0]]))
    >>> batch.add("clay", (0.6, 0.4, 0.3), sphere(0.5, 0), poses([[0, 2, 0]]))
    >>> [(m.name, len(m.faces)) for m in batch.meshes()]
    [('clay', 44)]
    """

    def __init__(self) -> None:
        self._albedo: dict[str, tuple[float, float, float]] = {}
        self._parts: dict[str, list[tuple[np.ndarray, np.ndarray, np.ndarray]]] = {}
        self._meshes: list[Mesh] | None = None  # meshes() since the last add()

    def add(
        self,
        material: str,
        albedo: ArrayLike,
        template: Mesh,
        matrices: ArrayLike,
    ) -> None:
        """Place copies of ``template`` under each affine matrix of ``matrices`` ((K,) 4x4).

        Templates without normals get area-weighted ones (exact face normals for meshes whose
        faces do not share vertices, such as boxes), so every batch shades smoothly.
        Mirroring matrices (negative determinant) reverse the winding, so faces stay
        outward.

        Parameters
        ----------
        material : str
            Name of the material (and of the mesh it ends up in).
        albedo : array_like
            Linear RGB; one material must always have the same albedo.
        template : Mesh
            The shape to copy.
        matrices : array_like
            (K, 4, 4) or (4, 4) affine placements (:func:`poses`).

        Examples
        --------
        >>> from softrice.scenes.primitives import box
        >>> batch = MaterialBatcher()
        >>> batch.add("wood", (0.5, 0.3, 0.1), box(1.0), poses([[0, 0, 0], [3, 0, 0]]))
        >>> len(batch.meshes()[0].faces)
        24
        """
        albedo_t = tuple(float(x) for x in np.asarray(albedo, dtype=np.float64))
        if self._albedo.setdefault(material, albedo_t) != albedo_t:
            raise ValueError(f"material {material!r} was given two albedos")
        m = np.asarray(matrices, dtype=np.float64).reshape(-1, 4, 4)
        if len(m) == 0:
            return
        normals = template.normals
        if normals is None:
            normals = area_weighted_normals(template.positions, template.faces)
        linear, offset = m[:, :3, :3], m[:, :3, 3]
        positions = np.einsum("kij,nj->kni", linear, template.positions) + offset[:, None, :]
        normals = np.einsum("nj,kji->kni", normals, np.linalg.inv(linear))
        normals /= np.linalg.norm(normals, axis=2, keepdims=True)
        n = len(template.positions)
        mirrored = np.linalg.det(linear) < 0.0
        faces = np.where(mirrored[:, None, None], template.faces[:, ::-1], template.faces)
        faces = faces + (n * np.arange(len(m)))[:, None, None]
        self._meshes = None
        self._parts.setdefault(material, []).append(
            (positions.reshape(-1, 3), faces.reshape(-1, 3), normals.reshape(-1, 3))
        )

    def meshes(self) -> list[Mesh]:
        """One smooth-shaded mesh per material, in the order materials were first used.

        The meshes' arrays are views into one positions and one normals buffer, which
        :func:`~softrice.scene.merge_meshes` then shares instead of copying; each copy placed
        by :meth:`add` is freed once it is in the buffer (the material keeps its mesh's
        arrays as its one part), so the copies and the buffers are not all held at once.

        Returns
        -------
        list of Mesh
            One mesh per material, with vertex normals.

        Examples
        --------
        >>> from softrice.scenes.primitives import box
        >>> batch = MaterialBatcher()
        >>> batch.add("steel", (0.6, 0.6, 0.6), box(1.0), poses([[0, 0, 0]]))
        >>> batch.add("wood", (0.5, 0.3, 0.1), box(1.0), poses([[2, 0, 0]]))
        >>> [m.name for m in batch.meshes()]
        ['steel', 'wood']
        """
        if self._meshes is None:
            self._meshes = self._emit()
        return list(self._meshes)

    def _emit(self) -> list[Mesh]:
        n_vertices = sum(len(p) for parts in self._parts.values() for p, _, _ in parts)
        positions, normals = np.empty((n_vertices, 3)), np.empty((n_vertices, 3))
        out, start = [], 0
        for material, parts in self._parts.items():
            stop = start + sum(len(p) for p, _, _ in parts)
            faces = np.empty((sum(len(f) for _, f, _ in parts), 3), dtype=np.int64)
            vertex, face = start, 0
            while parts:  # free each copy once it is in the buffers
                p, f, nrm = parts.pop(0)
                positions[vertex : vertex + len(p)] = p
                normals[vertex : vertex + len(p)] = nrm
                np.add(f, vertex - start, out=faces[face : face + len(f)])
                vertex, face = vertex + len(p), face + len(f)
            parts.append((positions[start:stop], faces, normals[start:stop]))
            mesh = Mesh._adopt(*parts[0][:2], self._albedo[material], parts[0][2], material)
            out.append(mesh)
            start = stop
        positions.setflags(write=False)
        normals.setflags(write=False)
        return out
