"""Instancing for procedural scenes: many transformed copies of small meshes, one mesh per material.

A procedural scene such as the sushi bar places thousands of plates, cups and stools. Giving
each its own :class:`~softrice.scene.Mesh` would make thousands of tiny meshes; instead a
:class:`MaterialBatcher` collects the copies per material (name and albedo) and emits one mesh
per material. The transforms are applied to all copies of a template at once with NumPy, and
normals by the inverse transpose, so building a scene of a few 100 000 triangles takes well
under a second.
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
    """Collects transformed copies of template meshes and emits one :class:`Mesh` per material."""

    def __init__(self) -> None:
        self._albedo: dict[str, tuple[float, float, float]] = {}
        self._parts: dict[str, list[tuple[np.ndarray, np.ndarray, np.ndarray]]] = {}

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
        self._parts.setdefault(material, []).append(
            (positions.reshape(-1, 3), faces.reshape(-1, 3), normals.reshape(-1, 3))
        )

    def meshes(self) -> list[Mesh]:
        """One smooth-shaded mesh per material, in the order materials were first used."""
        out = []
        for material, parts in self._parts.items():
            offsets = np.cumsum([0] + [len(p) for p, _, _ in parts[:-1]])
            out.append(
                Mesh(
                    np.concatenate([p for p, _, _ in parts]),
                    np.concatenate([f + o for (_, f, _), o in zip(parts, offsets, strict=True)]),
                    albedo=self._albedo[material],
                    normals=np.concatenate([nrm for _, _, nrm in parts]),
                    name=material,
                )
            )
        return out
