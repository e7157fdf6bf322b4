"""Motion: a camera moving over frames, and the shimmer of shadow edges it shows.

Cascaded shadow maps are re-fitted every frame. When the camera moves, each cascade's box
moves with it, the scene is rasterized onto a new texel grid, and the stair steps of a
shadow edge crawl over surfaces that did not move: *shimmer*, the complaint users of
cascaded shadows raise most (Valient 2008; Pettineo 2013; Lauritzen et al. 2011 report it
nearly gone for SDSM at 4 x 2048²). This module makes it visible and measurable:

* :class:`CameraPath` and :func:`camera_path`: a camera over N frames (a ``dolly`` along the
  view direction, a sideways ``strafe``, a slow ``turn``, or :func:`keyframes`).
* :func:`render_path`: every frame rendered with the same settings, reusing what is valid
  across frames (compiled kernels, the merged geometry and its ray-query structure, and the
  previous frame's cascades for the hysteresis of ``shadows/stabilize.py``).
* :func:`shimmer`: the surface points seen in the first frame stay where they are; each
  frame's cascades are looked up *at those same points*. The ray-traced truth of a fixed
  point under a fixed sun does not change, so every change of a point's lit/shadowed state
  between consecutive frames is shimmer. The metric is the fraction of points (visible in
  both frames and facing the light) that change, averaged over the frame pairs, next to
  the temporal standard deviation of their visibility.

Lesson 05 shows the shimmer of PSSM unstabilised and stabilised on a strafe side by side;
``softrice tradeoff``'s motion family measures shimmer against texel density and time.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from softrice import transforms, validation
from softrice.gbuffer import GBuffer
from softrice.scene import Camera, Scene, transform_matrix

PATHS = ("dolly", "strafe", "turn", "sway")
#: What ``softrice render --path`` offers: the moves above and a scene's own keyframes.
SCENE_PATHS = (*PATHS, "keyframes")


@dataclass(frozen=True)
class CameraPath:
    """The camera of every frame, in order.

    Examples
    --------
    >>> cam = Camera.look_at((0, 1, 5), (0, 1, 0))
    >>> path = camera_path(cam, "strafe", 3, amount=0.2)
    >>> [round(float(c.eye[0]), 3) for c in path.cameras]
    [0.0, 0.1, 0.2]
    """

    cameras: tuple[Camera, ...]
    name: str = "path"

    def __post_init__(self) -> None:
        cameras = tuple(self.cameras)
        if not cameras or not all(isinstance(c, Camera) for c in cameras):
            raise ValueError("cameras must be a non-empty sequence of Camera")
        object.__setattr__(self, "cameras", cameras)

    def __len__(self) -> int:
        return len(self.cameras)


def _moved(camera: Camera, eye: np.ndarray, target: np.ndarray) -> Camera:
    return dataclasses.replace(camera, eye=eye, target=target)


def _check_frames(frames: int) -> int:
    return validation.integer(frames, "frames", 1)


def camera_path(camera: Camera, kind: str, frames: int, amount: float | None = None) -> CameraPath:
    """A camera moving from ``camera`` over ``frames`` frames.

    Parameters
    ----------
    camera : Camera
        The first frame's camera.
    kind : {"dolly", "strafe", "turn", "sway"}
        ``dolly``: forward along the view direction; ``strafe``: to the camera's right;
        ``turn``: a yaw about the world's up through the eye; ``sway``: forward and back
        again (``amount * sin(2 pi t)``), the move where a box size near a quantisation
        step would flip back and forth without hysteresis.
    frames : int
        Number of frames (>= 1); the first is ``camera`` itself.
    amount : float, optional
        The whole move: metres for dolly and strafe (default 2 % of the eye-target
        distance) and for sway (its swing, default 30 %), degrees for turn (default 1).

    Returns
    -------
    CameraPath

    Examples
    --------
    >>> cam = Camera.look_at((0, 0, 10), (0, 0, 0))
    >>> path = camera_path(cam, "dolly", 2)
    >>> round(float(path.cameras[-1].eye[2]), 3)
    9.8
    """
    frames = _check_frames(frames)
    if kind not in PATHS:
        raise ValueError(f"kind must be one of {', '.join(PATHS)}, got {kind!r}")
    distance = float(np.linalg.norm(camera.target - camera.eye))
    default = {"turn": 1.0, "sway": 0.3 * distance}.get(kind, 0.02 * distance)
    amount = default if amount is None else float(amount)
    if not math.isfinite(amount):
        raise ValueError(f"amount must be a finite number, got {amount!r}")
    ts = np.linspace(0.0, 1.0, frames) if frames > 1 else np.zeros(1)
    if kind == "sway":
        ts = np.sin(2.0 * np.pi * np.arange(frames) / frames)
    forward = camera.forward
    right = np.cross(forward, camera.up)
    right /= np.linalg.norm(right)
    cameras = []
    for t in ts:
        if kind == "turn":
            yaw = transform_matrix(rotate=(0.0, amount * t, 0.0))[:3, :3]
            cameras.append(
                _moved(camera, camera.eye, camera.eye + yaw @ (camera.target - camera.eye))
            )
        else:
            step = (right if kind == "strafe" else forward) * amount * t
            cameras.append(_moved(camera, camera.eye + step, camera.target + step))
    return CameraPath(tuple(cameras), kind)


def keyframes(cameras: Sequence[Camera], frames: int) -> CameraPath:
    """``frames`` cameras interpolated linearly through key cameras at equal spacing.

    Eye, target, up and field of view are interpolated; near, far and aspect come from
    the first key.

    Examples
    --------
    >>> a = Camera.look_at((0, 1, 5), (0, 1, 0))
    >>> b = Camera.look_at((2, 1, 5), (2, 1, 0))
    >>> [float(c.eye[0]) for c in keyframes([a, b], 5).cameras]
    [0.0, 0.5, 1.0, 1.5, 2.0]
    """
    frames = _check_frames(frames)
    keys = list(cameras)
    if not keys or not all(isinstance(c, Camera) for c in keys):
        raise ValueError("cameras must be a non-empty sequence of Camera")
    if len(keys) == 1:
        return CameraPath((keys[0],) * frames, "keyframes")
    out = []
    for t in np.linspace(0.0, len(keys) - 1.0, frames):
        k = min(int(t), len(keys) - 2)
        f = t - k
        a, b = keys[k], keys[k + 1]
        out.append(dataclasses.replace(
            keys[0], eye=_mix(a.eye, b.eye, f), target=_mix(a.target, b.target, f),
            up=_mix(a.up, b.up, f), fov_y=float(_mix(a.fov_y, b.fov_y, f)),
        ))  # fmt: skip
    return CameraPath(tuple(out), "keyframes")


def _mix(u, v, f: float):
    return (1.0 - f) * u + f * v


def scene_path(scene: Scene, kind: str, frames: int, amount: float | None = None) -> CameraPath:
    """A path for ``scene``: a move of its camera (:func:`camera_path`) or, for
    ``"keyframes"``, its own ``scene.keyframes`` (:func:`keyframes`).

    Examples
    --------
    >>> import softrice as sr
    >>> len(scene_path(sr.builtin_scene("box-on-plane"), "turn", 4))
    4
    """
    if kind != "keyframes":
        return camera_path(scene.camera, kind, frames, amount)
    if not scene.keyframes:
        raise ValueError(
            f"scene {scene.name!r} has no keyframes: give [[keyframe]] tables in its TOML file "
            f"or choose a path among {', '.join(PATHS)}"
        )
    return keyframes(scene.keyframes, frames)


def with_camera(scene: Scene, camera: Camera) -> Scene:
    """``scene`` seen by ``camera``, sharing its merged geometry (and so its ray queries)."""
    moved = dataclasses.replace(scene, camera=camera)
    object.__setattr__(moved, "_merged", scene.merged())
    return moved


@dataclass
class Clip:
    """The frames of a camera path.

    ``frames[k]`` is a :class:`softrice.Frame` when :func:`render_path` kept the frames
    (``keep_frames=True``); otherwise ``frames`` holds the first frame only, and ``pictures``
    and the followed points' visibility (``followed``) are what remains of the others.
    """

    scene: Scene
    path: CameraPath
    frames: list = field(default_factory=list)
    seconds: list[float] = field(default_factory=list)
    pictures: list[np.ndarray] = field(default_factory=list)
    followed: tuple | None = None  # (points, [visibility (N,)], [seen (N,)]) per frame

    def images(self) -> list[np.ndarray]:
        """Display images (H, W, 3) float in [0, 1] of every frame."""
        return list(self.pictures)

    def save(self, out_dir: str | Path, stem: str = "frame", fps: float = 10.0) -> list[Path]:
        """Write ``frame_000.png``... and ``animation.gif`` (looping) into ``out_dir``."""
        from softrice import images

        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        pictures = self.images()
        paths = [images.write_png(out / f"{stem}_{k:03d}.png", p) for k, p in enumerate(pictures)]
        paths.append(write_animation(out / "animation.gif", pictures, fps))
        return paths


def write_animation(path: str | Path, pictures: Sequence[np.ndarray], fps: float = 10.0) -> Path:
    """A looping animated GIF of display images (float RGB in [0, 1]), written atomically."""
    import imageio.v3 as iio

    from softrice import images

    if not pictures:
        raise ValueError("pictures must hold at least one image")
    if not (math.isfinite(fps) and fps > 0):
        raise ValueError(f"fps must be a number > 0, got {fps!r}")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    frames = np.stack([images._encode_float(np.asarray(p)) for p in pictures])  # as PNGs are
    return images.atomic_write(
        path, lambda tmp: iio.imwrite(tmp, frames, extension=".gif", duration=1000.0 / fps, loop=0)
    )


def render_path(
    scene: Scene,
    path: CameraPath,
    width: int = 640,
    height: int = 360,
    *,
    progress: Callable[[str], None] | None = None,
    keep_frames: bool = True,
    shimmer_stride: int = 1,
    **settings,
) -> Clip:
    """Render every camera of ``path`` with the same ``render`` settings.

    Parameters
    ----------
    scene : Scene
        The scene; its camera is replaced by each of the path's.
    path : CameraPath
        The cameras, one per frame.
    width, height : int
        Image size of every frame.
    progress : callable, optional
        Called with one line per frame ("frame 3/24: 0.41 s").
    keep_frames : bool
        Keep every :class:`softrice.Frame` (True), or only the first one, each frame's
        display image and what :func:`shimmer` needs (False: memory for one frame, not N).
    shimmer_stride : int
        With ``keep_frames=False``: follow every ``shimmer_stride``-th pixel's point.
    **settings
        Keyword arguments of :func:`softrice.render` (partition, shadow_filter, ...).

    Returns
    -------
    Clip
        The frames and the seconds each took.

    Examples
    --------
    >>> import softrice as sr
    >>> scene = sr.builtin_scene("box-on-plane")
    >>> clip = render_path(scene, camera_path(scene.camera, "strafe", 2), 32, 18,
    ...                    shadow_filter="hard")
    >>> len(clip.frames), clip.frames[1].image.shape
    (2, (18, 32, 3))
    """
    from softrice.pipeline import render
    from softrice.views import display_image

    if not isinstance(path, CameraPath):
        raise ValueError(f"path must be a CameraPath, got {type(path).__name__}")
    clip = Clip(scene, path)
    previous, light = None, scene.light.direction
    for k, camera in enumerate(path.cameras):
        t = time.perf_counter()
        frame = render(with_camera(scene, camera), width, height,
                       previous_shadows=previous, **settings)  # fmt: skip
        clip.seconds.append(time.perf_counter() - t)
        clip.pictures.append(display_image(frame))
        if keep_frames or k == 0:
            clip.frames.append(frame)
        if not keep_frames:  # follow the first frame's points now, then let the frame go
            if clip.followed is None:
                clip.followed = (surface_points(frame.gbuffer, light, shimmer_stride), [], [])
            points, vis, seen = clip.followed
            seen.append(seen_by(points, frame, camera))
            vis.append(visibility_at(points, frame, camera, light))
        previous = frame.shadows
        if progress is not None:
            progress(f"frame {k + 1}/{len(path)}: {clip.seconds[-1]:.2f} s")
    return clip


# --- shimmer -------------------------------------------------------------------------------


@dataclass(frozen=True)
class SurfacePoints:
    """Fixed surface points (N, 3) with their normals and (N, 2) pixels (row, column) in
    the G-buffer they came from."""

    position: np.ndarray
    normal: np.ndarray
    pixel: np.ndarray


def surface_points(gbuffer: GBuffer, light_direction: np.ndarray, stride: int = 1) -> SurfacePoints:
    """The G-buffer's points that face the light (N·L > 0), every ``stride``-th pixel."""
    mask = gbuffer.mask.copy()
    if stride > 1:
        keep = np.zeros_like(mask)
        keep[::stride, ::stride] = True
        mask &= keep
    to_light = -np.asarray(light_direction, np.float64)
    facing = np.einsum("...k,k->...", np.nan_to_num(gbuffer.normal.astype(np.float64)), to_light)
    mask &= facing > 0.0
    return SurfacePoints(gbuffer.position[mask].astype(np.float64), gbuffer.normal[mask],
                         np.argwhere(mask))  # fmt: skip


def seen_by(points: SurfacePoints, frame, camera: Camera, tolerance_px: float = 1.5) -> np.ndarray:
    """(N,) bool: the points this frame's camera sees (on screen, not hidden).

    A point counts as seen when the G-buffer surface at its pixel lies on the point's own
    surface: within ``tolerance_px`` pixel footprints of the point's tangent plane, and
    within that many footprints along the surface, stretched by ``1 / cos`` of the viewing
    angle (a grazing floor's pixel covers a long strip of it; capped at 20 footprints).
    """
    g = frame.gbuffer
    height, width = g.shape
    clip = transforms.to_clip(points.position, camera.view_projection(width / height))
    w = clip[:, 3]
    with np.errstate(invalid="ignore", divide="ignore"):
        x = (clip[:, 0] / w + 1.0) * 0.5 * width
        y = (1.0 - clip[:, 1] / w) * 0.5 * height
    inside = (w > 0) & (x >= 0) & (x < width) & (y >= 0) & (y < height)
    j = np.clip(np.nan_to_num(x).astype(np.int64), 0, width - 1)
    i = np.clip(np.nan_to_num(y).astype(np.int64), 0, height - 1)
    offset = g.position[i, j].astype(np.float64) - points.position
    footprint = w * 2.0 * math.tan(math.radians(camera.fov_y) / 2.0) / height
    normal = points.normal.astype(np.float64)
    view = camera.eye - points.position
    cos = np.abs(np.einsum("nk,nk->n", normal, view)) / np.linalg.norm(view, axis=1)
    across = np.abs(np.einsum("nk,nk->n", normal, offset))  # off the point's tangent plane
    along = np.linalg.norm(offset, axis=1)
    reach = tolerance_px * footprint
    with np.errstate(invalid="ignore"):
        same_surface = (across <= reach) & (along <= reach / np.maximum(cos, 0.05))
        return inside & g.mask[i, j] & same_surface


def visibility_at(points: SurfacePoints, frame, camera: Camera, light_direction) -> np.ndarray:
    """(N,) float32: the frame's shadow technique looked up at fixed surface points.

    Each point uses the cascade its view depth in ``camera`` falls into; the lookup is the
    frame's own (``shadows/lookup.py`` with the frame's settings).
    """
    from softrice.settings import TABLE, build
    from softrice.shadows.cascades import _pixel_index
    from softrice.shadows.lookup import lookup_options, shadow_lookup

    n = len(points.position)
    shadows = frame.shadows
    if shadows is None or not shadows.cascades:
        return np.ones(n, np.float32)
    view = points.position @ camera.view[:3, :3].T + camera.view[:3, 3]
    depth = (-view[:, 2]).astype(np.float32)[:, None]
    index = _pixel_index(depth, shadows.splits)
    g = GBuffer(
        position=points.position.astype(np.float32)[:, None, :],
        normal=points.normal.astype(np.float32)[:, None, :],
        albedo=np.zeros((n, 1, 3), np.float32),
        view_depth=depth,
        depth=np.zeros((n, 1), np.float32),
        triangle=np.zeros((n, 1), np.int32),
        mesh=np.zeros((n, 1), np.int32),
    )
    at_points = dataclasses.replace(shadows, index=index)
    # the lookup's settings; stabilize is left out (frame.json records a Stabilization as
    # the dict of its fields, which the table does not take back, and the lookup ignores it)
    st = build({k: v for k, v in frame.settings.items() if k in TABLE and k != "stabilize"})
    vis = shadow_lookup(g, at_points, light_direction, st.shadows.shadow_filter,
                        **lookup_options(st.shadows, st.moments))  # fmt: skip
    return vis[:, 0]


def shimmer_fraction(visibility: np.ndarray, seen: np.ndarray, threshold: float = 0.5) -> float:
    """Mean over consecutive frame pairs of the fraction of points that change lit state.

    Parameters
    ----------
    visibility : (K, N) array_like
        Visibility of N fixed points in K frames.
    seen : (K, N) array_like of bool
        Which points each frame sees; a pair counts the points seen in both frames.
    threshold : float
        A point is lit where visibility >= threshold.

    Returns
    -------
    float
        0 for a still image; NaN with fewer than two frames or no common points.

    Examples
    --------
    >>> v = [[1, 1, 0, 0], [1, 0, 0, 0], [1, 1, 0, 0]]
    >>> shimmer_fraction(v, np.ones((3, 4), bool))  # one of four points flips twice
    0.25
    """
    v = np.asarray(visibility, dtype=np.float64)
    s = np.asarray(seen, dtype=bool)
    if v.ndim != 2 or v.shape != s.shape:
        raise ValueError(
            f"visibility and seen must be (K, N) of one shape, got {v.shape}, {s.shape}"
        )
    lit = v >= threshold
    fractions = []
    for k in range(len(v) - 1):
        both = s[k] & s[k + 1] & np.isfinite(v[k]) & np.isfinite(v[k + 1])
        if both.any():
            fractions.append(float(np.mean(lit[k][both] != lit[k + 1][both])))
    return float(np.mean(fractions)) if fractions else math.nan


def temporal_std(visibility: np.ndarray, seen: np.ndarray) -> float:
    """Mean over the points seen in every frame of their visibility's standard deviation.

    Examples
    --------
    >>> temporal_std([[1.0, 0.0], [0.0, 0.0]], np.ones((2, 2), bool))
    0.25
    """
    v = np.asarray(visibility, dtype=np.float64)
    always = np.all(np.asarray(seen, dtype=bool), axis=0) & np.all(np.isfinite(v), axis=0)
    return float(np.mean(np.std(v[:, always], axis=0))) if always.any() else math.nan


def _follow(clip: Clip, stride: int) -> tuple[SurfacePoints, np.ndarray, np.ndarray]:
    """The first frame's light-facing points, their visibility (K, N) and seen flags."""
    if clip.followed is not None:  # followed while rendering (render_path, keep_frames=False)
        points, vis, seen = clip.followed
        return points, np.array(vis), np.array(seen)
    light = clip.scene.light.direction
    points = surface_points(clip.frames[0].gbuffer, light, stride)
    vis, seen = [], []
    for frame, camera in zip(clip.frames, clip.path.cameras, strict=True):
        seen.append(seen_by(points, frame, camera))
        vis.append(visibility_at(points, frame, camera, light))
    return points, np.array(vis), np.array(seen)


def shimmer(clip: Clip, stride: int = 1) -> dict[str, float]:
    """Shimmer of a rendered clip, on the first frame's surface points that face the light.

    Returns
    -------
    dict
        ``shimmer``: :func:`shimmer_fraction`; ``temporal_std``: :func:`temporal_std`;
        ``points``: how many points were followed.
    """
    points, v, s = _follow(clip, stride)
    return {
        "shimmer": shimmer_fraction(v, s),
        "temporal_std": temporal_std(v, s),
        "points": int(len(points.position)),
    }


def shimmer_map(clip: Clip, threshold: float = 0.5) -> np.ndarray:
    """(H, W) bool in the first frame: the pixels whose point changed lit state at least once
    between two consecutive frames that both see it."""
    points, v, s = _follow(clip, 1)
    lit = v >= threshold
    changed = np.any((lit[1:] != lit[:-1]) & s[1:] & s[:-1], axis=0)
    out = np.zeros(clip.frames[0].gbuffer.shape, bool)
    out[points.pixel[changed, 0], points.pixel[changed, 1]] = True
    return out
