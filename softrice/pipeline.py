"""``softrice.render``: a scene in, a :class:`Frame` of every buffer out.

The stages follow the design's pipeline, one module each: the camera view is rasterized
into a visibility buffer (``raster.py``) and interpolated into a G-buffer (``gbuffer.py``);
cascaded shadow maps give each pixel its light visibility (``cascades.py`` with ``pcf.py``
or the filterable maps of ``filterable.py``); volumetric obscurance works on the camera's
depth buffer (``obscurance/``); the deferred stage shades it all (``deferred.py``). Each
stage is timed (``frame.timings``) and can report progress; a stage the settings do not
ask for does no work (no shadows: visibility 1; no obscurance: 0). Lesson 16 walks
through it on the sushi bar.
"""

from __future__ import annotations

import json
import re
import textwrap
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from softrice import antialias, images, views
from softrice.deferred import shade
from softrice.gbuffer import GBuffer, build_gbuffer
from softrice.raster import RasterResult, rasterize, validate_size
from softrice.scene import Scene
from softrice.settings import (
    BIAS_OPTIONS,
    DEFAULTS_RULE,
    TABLE,
    MomentSettings,
    ObscuranceSettings,
    Settings,
    ShadowSettings,
    build,
    numpydoc_parameters,
)
from softrice.settings import PRESETS as PRESETS  # sr.pipeline.PRESETS, the public name
from softrice.shadows.cascades import CascadeSet, build_cascades
from softrice.shadows.filterable import render_moment_maps
from softrice.shadows.lightspace import affine_points
from softrice.shadows.lookup import lookup_options, shadow_lookup
from softrice.shadows.pcf import Bias
from softrice.shadows.stabilize import Stabilization

PARTITIONS = TABLE["partition"].choices
SHADOW_FILTERS = TABLE["shadow_filter"].choices
OBSCURANCES = TABLE["obscurance"].choices
OBSCURANCE_RAMPS = TABLE["obscurance_ramp"].choices


@dataclass
class Frame:
    """One rendered frame: the image and every intermediate buffer (see the design).

    image (H, W, 3) float32 linear colour (NaN where empty); gbuffer; visibility (H, W)
    float32 light visibility in [0, 1]; obscurance (H, W) float32 in [0, 1] (0 = open);
    cascade (H, W) int8 cascade index (-1 where empty or without shadow maps);
    timings: stage name -> seconds; settings: the scene's name and the checked options
    (``softrice.settings.Settings.record``, what ``frame.json`` keeps); raster: the
    camera's visibility buffer (with ``samples > 1`` the MSAA one: ids per sample, no
    barycentrics); shadows: the cascades and their maps (None without);
    coverage: with ``samples > 1``, (H, W) float32 share of each pixel's samples that see a
    surface (``image`` is then the box-resolved colour premultiplied by it,
    ``softrice/antialias.py``), None with one sample. Every other buffer is the pixel
    centres'.
    """

    image: np.ndarray
    gbuffer: GBuffer
    visibility: np.ndarray
    obscurance: np.ndarray
    cascade: np.ndarray
    timings: dict[str, float]
    settings: dict[str, object]
    raster: RasterResult = field(repr=False)
    shadows: CascadeSet | None = field(default=None, repr=False)
    coverage: np.ndarray | None = field(default=None, repr=False)

    def views(self) -> dict[str, np.ndarray]:
        """Display images (float RGB in [0, 1]) of the image and every buffer, by file stem.

        Built by ``softrice.views.frame_views``, which also holds each view's key."""
        return {name: view.image for name, view in views.frame_views(self).items()}

    def save(self, out_dir: str | Path) -> list[Path]:
        """Write every view as PNG with its key, a contact sheet and ``frame.json``.

        The PNGs come from ``softrice.views.write_views``. Each file is written atomically
        (a temporary file, then a rename), so a failure never leaves a half-written file.
        Files an earlier frame wrote into the same folder that this one does not (e.g.
        ``shadow_map_3.png`` after a render with fewer cascades) are removed; other files
        are left alone. Returns the paths written.
        """
        out = prepare_output_dir(out_dir)
        paths = views.write_views(self, out)
        paths.append(_write_json(out / "frame.json", self.summary()))
        remove_stale_frame_files(out, {p.name for p in paths})
        return paths

    def summary(self) -> dict[str, object]:
        """Settings, timings and counts, as plain JSON-able values."""
        return {
            "settings": self.settings,
            "timings_s": {k: round(v, 6) for k, v in self.timings.items()},
            "raster_stats": self.raster.stats,
            "cascades": _cascade_summary(self.shadows),
            "covered_pixels": int(self.gbuffer.mask.sum()),
        }


def _cascade_summary(shadows: CascadeSet | None) -> list[dict[str, object]]:
    if shadows is None:
        return []
    return [
        {
            "index": c.index,
            "near": c.near,
            "far": c.far,
            "skipped": bool(c.skipped),
            "size": c.size,
            "casters": int(c.casters.size),
            "texel_m": c.texel_world,
            "depth_range_m": c.depth_range,
        }
        for c in shadows.cascades
    ]


#: The names of the files ``Frame.save`` writes (views, contact sheet, summary).
FRAME_FILE = re.compile(
    r"(image|depth|view_depth|normal|albedo|triangle|mesh|visibility|obscurance|cascade"
    r"|texel_density|shadow_map_\d+|contact_sheet|frame_\d+)\.png|frame\.json"
    r"|animation\.gif|motion\.json|index\.html"
)


def remove_stale_frame_files(out: Path, written: set[str]) -> list[Path]:
    """Delete the files of an earlier frame in ``out`` that are not in ``written``."""
    stale = [p for p in out.iterdir()
             if p.is_file() and FRAME_FILE.fullmatch(p.name) and p.name not in written]  # fmt: skip
    for p in stale:
        p.unlink(missing_ok=True)
    return stale


def prepare_output_dir(out_dir: str | Path) -> Path:
    """Create ``out_dir`` if needed and check that files can be written into it."""
    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise ValueError(f"cannot create output folder {str(out)!r}: {e.strerror}") from e
    if not out.is_dir():
        raise ValueError(f"output path {str(out)!r} exists and is not a folder")
    probe = out / ".softrice-write-test"
    try:
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as e:
        raise ValueError(f"output folder {str(out)!r} is not writable: {e.strerror}") from e
    return out


def _write_json(path: Path, data: dict) -> Path:
    text = json.dumps(data, indent=2) + "\n"
    return images.atomic_write(path, lambda tmp: tmp.write_text(text))


Progress = Callable[[str], None]


def _quiet(message: str) -> None:
    pass


def _shadow_stage(
    scene: Scene,
    gbuffer: GBuffer,
    aspect: float,
    s: ShadowSettings,
    m: MomentSettings,
    previous: CascadeSet | None,
    timings: dict[str, float],
    progress: Progress,
) -> tuple[np.ndarray, np.ndarray, CascadeSet | None]:
    """Cascaded shadow maps and the per-pixel visibility: (visibility, cascade, shadows);
    ``previous``: the last frame's cascades (for stabilisation's hysteresis)."""
    mask = gbuffer.mask
    if s.shadow_filter is None:
        lit = np.where(mask, 1.0, np.nan).astype(np.float32)
        return lit, np.full(mask.shape, -1, np.int8), None
    size = "auto" if s.shadow_size is None else s.shadow_size
    progress(f"shadow maps: {s.partition}, {s.cascades} cascades of {size}² texels")
    shadows = build_cascades(
        scene, gbuffer, aspect, s.partition, s.cascades, s.shadow_size, lam=s.lam,
        stabilize=s.stabilize, splits=s.splits, blend=s.blend, samples=m.shadow_msaa,
        previous=previous, balance=s.balance, texel_shape=s.texel_shape,
        shadow_size_max=s.shadow_size_max, shadow_density=s.shadow_density,
    )  # fmt: skip
    for stage, seconds in shadows.timings.items():  # fit, reduce, shadow_maps
        timings[stage if stage.startswith("shadow") else f"shadow_{stage}"] = seconds
    if s.moments:
        t = time.perf_counter()
        sigma = m.shadow_blur if m.shadow_blur_m is None else shadows.texels(m.shadow_blur_m)
        shown = " / ".join(f"{x:.3g}" for x in np.atleast_1d(sigma))
        progress(f"shadow filter: {s.shadow_filter} moments, blur sigma {shown} texels")
        fill = "blur" if m.shadow_fill_empty is None else m.shadow_fill_empty
        render_moment_maps(shadows, s.shadow_filter, sigma, m.evsm_exponents, fill,
                           m.shadow_blur_truncate)  # fmt: skip
        timings["shadow_filter"] = time.perf_counter() - t
    t = time.perf_counter()
    progress(f"shadow lookup: {s.shadow_filter}")
    visibility = shadow_lookup(gbuffer, shadows, scene.light.direction, s.shadow_filter,
                               **lookup_options(s, m))  # fmt: skip
    timings["shadow_lookup"] = time.perf_counter() - t
    return visibility, shadows.index, shadows


def _obscurance_stage(
    scene: Scene,
    gbuffer: GBuffer,
    o: ObscuranceSettings,
    timings: dict[str, float],
    progress: Progress,
) -> tuple[np.ndarray, float | None]:
    """Volumetric obscurance of the camera's depth buffer: (obscurance, radius used)."""
    mask = gbuffer.mask
    if o.obscurance is None:
        return np.where(mask, 0.0, np.nan).astype(np.float32), None
    from softrice.obscurance import default_radius

    t = time.perf_counter()
    depth, fov = gbuffer.view_depth, scene.camera.fov_y
    radius = default_radius(depth) if o.obscurance_radius is None else o.obscurance_radius
    from softrice.obscurance.upsample import at_scale, reduced_shape

    scale = o.obscurance_scale
    if scale > 1:
        h, w = reduced_shape(*depth.shape, scale)
        progress(f"obscurance: at 1/{scale} resolution ({w}x{h}), depth-aware upsample")
    result = at_scale(_obscurance_technique(o, radius, progress), depth, fov, scale)
    from softrice.obscurance.hemisphere import apply_remap

    result = apply_remap(result, o.obscurance_remap)
    timings["obscurance"] = time.perf_counter() - t
    return np.where(mask, result, np.nan).astype(np.float32), radius


def _obscurance_technique(
    o: ObscuranceSettings, radius: float, progress: Progress
) -> Callable[[np.ndarray, float], np.ndarray]:
    """``fn(view_depth, fov_y) -> obscurance`` of the chosen technique at ``radius`` metres,
    with line sampling's bilateral blur (its sigma in pixels of the grid it runs on: the
    image's divided by ``obscurance_scale``, the same width on the image)."""
    if o.obscurance == "ls":
        from softrice.obscurance.line_sampling import line_sampling

        n = o.obscurance_samples
        progress(f"obscurance: line sampling, {n} samples, radius {radius:.3g} m")
        if o.obscurance_blur <= 0.0:
            return lambda d, fov: line_sampling(d, radius, fov, samples=n, seed=o.seed)
        from softrice.obscurance.bilateral import bilateral_blur

        sigma = o.obscurance_blur / o.obscurance_scale
        progress(f"obscurance: bilateral blur, sigma {o.obscurance_blur:g} px")
        return lambda d, fov: bilateral_blur(
            line_sampling(d, radius, fov, samples=n, seed=o.seed), d, sigma,
            o.obscurance_blur_depth,
        )  # fmt: skip
    if o.obscurance == "as":
        from softrice.obscurance.area_sampling import area_sampling

        progress(f"obscurance: area sampling, radius {radius:.3g} m")
        return lambda d, fov: area_sampling(d, radius, fov)
    from softrice.obscurance.mbvo import mbvo

    progress(f"obscurance: MBVO ({o.obscurance_ramp} ramp), radius {radius:.3g} m")
    return lambda d, fov: mbvo(d, radius, fov, ramp=o.obscurance_ramp)


def _settings(options: dict[str, object], bias: Bias | None) -> Settings:
    """``render``'s keyword arguments as checked stage settings (``bias`` as its numbers)."""
    if bias is not None:
        if not isinstance(bias, Bias):
            raise ValueError(f"bias must be a softrice.shadows.pcf.Bias or None, got {bias!r}")
        options.update({name: getattr(bias, name.removeprefix("bias_"))
                        for name in BIAS_OPTIONS})  # fmt: skip
    return build(options)


def render(
    scene: Scene,
    width: int = 1280,
    height: int = 720,
    *,
    samples: int = 1,
    partition: str = "sdsm",
    cascades: int = 4,
    shadow_size: int | str | None = 1024,
    shadow_size_max: int = 2048,
    shadow_density: float = 16.0,
    shadow_filter: str | None = "pcf",
    obscurance: str | None = None,
    seed: int = 0,
    threads: int | None = None,
    lam: float = 0.5,
    stabilize: bool | str | Stabilization = "none",
    splits: str = "log",
    balance: str = "depth",
    texel_shape: str = "square",
    blend: float = 0.0,
    pcf_kernel: str = "poisson",
    pcf_radius: float = 1.5,
    pcf_taps: int = 16,
    pcf_radius_m: float | None = None,
    pcf_tap: str = "point",
    bias: Bias | None = None,
    shadow_msaa: int = 1,
    shadow_blur: float = 1.0,
    shadow_blur_m: float | None = None,
    msm_alpha: float | None = None,
    moment_depth_bias: float = 1e-4,
    vsm_min_variance: float = 1e-5,
    vsm_bleeding: float = 0.0,
    msm_bound: str = "hamburger",
    msm_bleeding: float = 0.0,
    evsm_exponent: float = 40.0,
    evsm_negative_exponent: float = 5.0,
    evsm_min_variance: float = 1e-8,
    evsm_bleeding: float = 0.0,
    shadow_fill_empty: int | None = 0,
    shadow_blur_truncate: float = 3.0,
    obscurance_radius: float | None = None,
    obscurance_samples: int = 32,
    obscurance_ramp: str = "continuous",
    obscurance_remap: str = "hemisphere",
    obscurance_blur: float = 0.0,
    obscurance_blur_depth: float = 0.02,
    obscurance_scale: int = 1,
    ambient: float = 0.5,
    exposure: float = 0.8,
    progress: Progress | None = None,
    previous_shadows: CascadeSet | None = None,
) -> Frame:
    """Render ``scene`` from its camera into a :class:`Frame`.

    The stages, in order: raster and G-buffer, shadows, obscurance, shading (module
    docstring). The keyword options are the rows of ``softrice.settings.OPTIONS`` (the
    table that also makes ``softrice render``'s flags); ``PRESETS`` holds named sets of
    them (``render(scene, **PRESETS["fast"])``).

    {defaults_rule}

    Parameters
    ----------
    scene : Scene
        The meshes, camera and sun (``softrice.builtin_scene``, ``softrice.load_scene``).
    {parameters}
    progress : callable or None, default None
        Called with a one-line message at the start of each stage.

    Returns
    -------
    Frame
        The image and every buffer; ``frame.settings`` holds the checked options
        (``softrice.settings.Settings.record``), with ``obscurance_radius`` the radius used.

    Raises
    ------
    ValueError
        A bad scene or option (one line naming it and what would be valid).

    Examples
    --------
    >>> import softrice as sr
    >>> frame = sr.render(sr.builtin_scene("box-on-plane"), 32, 18, shadow_size=64)
    >>> frame.image.shape, frame.settings["shadow_filter"], frame.settings["obscurance"]
    ((18, 32, 3), 'pcf', None)
    """
    if not isinstance(scene, Scene):
        raise ValueError(f"scene must be a softrice.Scene, got {type(scene).__name__}")
    if previous_shadows is not None and not isinstance(previous_shadows, CascadeSet):
        raise ValueError(f"previous_shadows must be a frame's shadows (CascadeSet) or None, "
                         f"got {type(previous_shadows).__name__}")  # fmt: skip
    given = locals()
    options = {name: given[name] for name in _KEYWORDS}
    s = _settings(options, bias)
    r = s.raster
    width, height, samples = validate_size(r.width, r.height, r.samples)  # and the memory
    progress = progress or _quiet
    timings: dict[str, float] = {}

    t = time.perf_counter()
    geometry = scene.merged()
    camera = scene.camera
    progress(f"raster: {geometry.triangle_count:,} triangles at {width}x{height}")
    clip = affine_points(geometry.positions, camera.view_projection(width / height))  # to_clip
    raster = rasterize(clip, geometry.faces, width, height, threads=r.threads)
    timings["raster"] = time.perf_counter() - t
    msaa = None
    if samples > 1:  # the samples' coverage; the pixel centres stay those of one sample
        t = time.perf_counter()
        msaa = rasterize(clip, geometry.faces, width, height, samples=samples, bary=False,
                         threads=r.threads)  # fmt: skip
        timings["raster_msaa"] = time.perf_counter() - t
    else:
        clip = None  # only the antialiasing reads it again: free it for the later stages

    t = time.perf_counter()
    progress("gbuffer")
    gbuffer = build_gbuffer(raster, geometry, camera.view, eye=camera.position)
    timings["gbuffer"] = time.perf_counter() - t

    visibility, cascade, shadows = _shadow_stage(
        scene, gbuffer, width / height, s.shadows, s.moments, previous_shadows, timings, progress
    )
    obscurance_buf, radius = _obscurance_stage(scene, gbuffer, s.obscurance, timings, progress)

    t = time.perf_counter()
    progress("shading")
    image = shade(gbuffer, scene.light, visibility, obscurance_buf, ambient=s.shading.ambient)
    timings["shading"] = time.perf_counter() - t
    settings = {"scene": scene.name, **s.record(), "obscurance_radius": radius}
    if s.shadows.shadow_size is None:  # the chosen edge is each cascade's "size"
        settings["shadow_size"] = "auto"
    frame = Frame(image, gbuffer, visibility, obscurance_buf, cascade, timings, settings,
                  raster, shadows)  # fmt: skip
    if msaa is not None:  # the edge fragments shaded and box-resolved (antialias.py)
        t = time.perf_counter()
        progress(f"antialias: shading the edge fragments of {samples} samples")
        lookup = lookup_options(s.shadows, s.moments) if shadows is not None else None
        frame.image, frame.coverage = antialias.resolve_frame(
            frame, scene, clip, msaa.triangle, lookup, ambient=s.shading.ambient
        )
        frame.raster = msaa
        timings["antialias"] = time.perf_counter() - t
    return frame


#: The keywords of ``render`` that are table rows (all but scene, bias, progress and
#: previous_shadows).
_KEYWORDS = tuple(name for name in TABLE if not name.startswith("bias_"))

if render.__doc__:  # the Parameters of the options come from the table (None under -OO)
    render.__doc__ = render.__doc__.replace("    {parameters}", numpydoc_parameters(" " * 4))
    _rule = textwrap.fill(DEFAULTS_RULE, 92, subsequent_indent=" " * 4, break_on_hyphens=False)
    render.__doc__ = render.__doc__.replace("{defaults_rule}", _rule)
