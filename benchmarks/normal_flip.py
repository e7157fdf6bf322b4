"""Silhouette normals of the G-buffer: how many pixels get a normal that points into the
face they show, or away from the camera (the two-sided flip of ``softrice/gbuffer.py``).

    .venv/bin/python benchmarks/normal_flip.py [WIDTH HEIGHT]

For every covered pixel of the sushi bar (default 640x360) it takes the face (geometric)
normal of the triangle seen, turned toward the camera, and counts the pixels whose
G-buffer normal n has ``n . face < 0`` (points into the visible face) and those with
``n . (eye - p) < 0`` (faces away from the camera).
"""

from __future__ import annotations

import sys

import numpy as np

import softrice as sr
from softrice.gbuffer import build_gbuffer
from softrice.transforms import to_clip


def silhouette_counts(scene: sr.Scene, width: int, height: int) -> dict[str, int]:
    """Covered pixels, normals into the visible face, normals facing away from the eye."""
    camera, geometry = scene.camera, scene.merged()
    clip = to_clip(geometry.positions, camera.view_projection(width / height))
    g = build_gbuffer(sr.rasterize(clip, geometry.faces, width, height), geometry,
                      camera.view, eye=camera.position)  # fmt: skip
    mask = g.mask
    p = g.position[mask].astype(np.float64)
    n = g.normal[mask].astype(np.float64)
    to_eye = camera.position - p
    face = geometry.face_normals[g.triangle[mask]]
    face = face * np.where(np.sum(face * to_eye, axis=1) < 0, -1.0, 1.0)[:, None]
    return {
        "covered": int(mask.sum()),
        "into_face": int(np.count_nonzero(np.sum(n * face, axis=1) < 0)),
        "away_from_eye": int(np.count_nonzero(np.sum(n * to_eye, axis=1) < 0)),
    }


if __name__ == "__main__":
    w, h = (int(a) for a in sys.argv[1:3]) if len(sys.argv) > 2 else (640, 360)
    print(w, h, silhouette_counts(sr.builtin_scene("sushi-bar"), w, h))
