"""The options of ``softrice.render`` in one table, and the typed settings of each stage.

Every option of a frame is one :class:`Option` row of :data:`OPTIONS`: its name (the keyword
of :func:`softrice.render`), its type, default, range or choices, a help text, the stages
that use it and the choice that makes it matter (``lam`` only with ``partition="pssm"``).
Everything else is derived from the table, so it cannot drift:

* the checks of :func:`build` (``render`` calls it first) and of :data:`PRESETS`;
* the flags, ``--help`` and defaults of ``softrice render`` (``softrice.tools.cli``);
* the ``Parameters`` section of ``render``'s docstring (:func:`numpydoc_parameters`);
* the ``settings`` of ``frame.json`` (:meth:`Settings.record`).

:func:`build` turns checked values into one small frozen dataclass per stage, so each stage
of the pipeline reads only its own settings: :class:`RasterSettings` (the camera view),
:class:`ShadowSettings` (cascaded shadow maps and their depth-comparison lookup),
:class:`MomentSettings` (filterable moment maps), :class:`ObscuranceSettings` and
:class:`ShadingSettings`.

Defaults: a row's default is ``render()``'s. ``softrice render`` starts from the *balanced*
preset instead; :data:`DEFAULTS_RULE` says where the two differ (``render``'s docstring and
``softrice render --help`` both print it).

References (the techniques the options choose between):

* PSSM: Zhang et al., "Parallel-split shadow maps for large-scale virtual environments",
  VRCIA 2006, https://doi.org/10.1145/1128923.1128975
* SDSM: Lauritzen, Salvi and Lefohn, "Sample distribution shadow maps", I3D 2011,
  https://doi.org/10.1145/1944745.1944761
* VSM: Donnelly and Lauritzen, "Variance shadow maps", I3D 2006,
  https://doi.org/10.1145/1111411.1111440
* MSM: Peters and Klein, "Moment shadow mapping", I3D 2015,
  https://doi.org/10.1145/2699276.2699277
* Volumetric obscurance: Loos and Sloan, "Volumetric obscurance", I3D 2010,
  https://doi.org/10.1145/1730804.1730829
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from softrice import validation
from softrice.raster import MAX_DIMENSION
from softrice.shadows.pcf import Bias
from softrice.shadows.stabilize import NAMES as STABILIZATIONS
from softrice.shadows.stabilize import Stabilization

#: The stages of a frame: name -> (title, what it does and where to read about it).
STAGES: dict[str, tuple[str, str]] = {
    "raster": (
        "camera view",
        "The camera's view is rasterized into a visibility buffer and a G-buffer "
        "(softrice/raster.py, softrice/gbuffer.py; lessons 01-02).",
    ),
    "shadows": (
        "shadows: cascaded shadow maps",
        "The camera's depth range is split into cascades; each gets its own shadow map, a "
        "depth render from the sun, that is looked up with a filter (softrice/shadows/; "
        "lessons 03-08; PSSM: https://doi.org/10.1145/1128923.1128975, SDSM: "
        "https://doi.org/10.1145/1944745.1944761).",
    ),
    "moments": (
        "shadows: filterable moment maps (vsm, msm, msm16, evsm2, evsm4)",
        "The shadow maps store moments of depth, which may be anti-aliased and blurred "
        "before the lookup (softrice/shadows/filterable.py; lessons 09-12; VSM: "
        "https://doi.org/10.1145/1111411.1111440, MSM: "
        "https://doi.org/10.1145/2699276.2699277, EVSM: Lauritzen and McCool, Layered "
        "Variance Shadow Maps, GI 2008).",
    ),
    "obscurance": (
        "obscurance: volumetric ambient occlusion",
        "How much of a sphere around each pixel is inside geometry, from the camera's depth "
        "buffer; it darkens the ambient term: ambient x (1 - obscurance) "
        "(softrice/obscurance/; lessons 13-15; https://doi.org/10.1145/1730804.1730829).",
    ),
    "shading": (
        "shading",
        "Lambertian deferred shading of the G-buffer (softrice/deferred.py; lesson 16).",
    ),
}

SHADOWED = ("hard", "pcf", "vsm", "msm", "msm16", "evsm2", "evsm4")  # all shadow_filters but None
COMPARING = ("hard", "pcf")  # the depth-comparison filters (softrice/shadows/pcf.py)
MOMENTS = ("vsm", "msm", "msm16", "evsm2", "evsm4")  # the filterable ones (filterable.py)
EVSM = ("evsm2", "evsm4")  # exponential VSM (softrice/shadows/evsm.py)


@dataclass(frozen=True)
class Option:
    """One option of a frame: a keyword of ``render`` and a flag of ``softrice render``.

    ``kind`` is int, float or str; ``lo``/``hi`` bound a number (``lo_open``: the
    bound itself is excluded); ``choices`` lists the valid values of a choice (None among
    them: "none" on the command line). ``auto`` says what None means for a number that may
    be left to softrice ("auto" on the command line). ``applies`` = (option, values): this
    option matters only when that option has one of those values. ``aliases`` = pairs
    (value, choice): other spellings ``render`` accepts (``stabilize=True`` is "full");
    ``objects``: types ``render`` takes as they are (a ``Stabilization``). ``stages``: the
    stage settings that hold it; ``recorded``: whether ``frame.json`` keeps it.
    """

    name: str
    kind: type
    default: Any
    help: str
    stages: tuple[str, ...]
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    choices: tuple = ()
    aliases: tuple[tuple[Any, Any], ...] = ()
    objects: tuple[type, ...] = ()
    auto: str = ""
    applies: tuple[str, tuple] | None = None
    metavar: str | None = None
    recorded: bool = True

    @property
    def flag(self) -> str:
        """The command-line flag: ``--shadow-size`` for ``shadow_size``."""
        return "--" + self.name.replace("_", "-")

    def check(self, value: Any) -> Any:
        """``value`` checked against the row and in its canonical type (ValueError if not)."""
        if self.auto and (value is None or (isinstance(value, str) and value == "auto")):
            return None
        if self.objects and isinstance(value, self.objects):
            return value
        plain = bool(value) if isinstance(value, np.bool_) else value
        for alias, meant in self.aliases:
            if plain is alias:  # identity: True is "full", but 1 is not
                return meant
        if self.choices:  # the message lists the aliases as valid too
            return validation.choice(value, self.name, (*self.choices, *dict(self.aliases)))
        if self.kind is int:
            return validation.integer(value, self.name, self.lo, self.hi)
        return validation.number(value, self.name, self.lo, self.hi, lo_open=self.lo_open)

    def parse(self, text: str) -> Any:
        """The value a command-line word stands for, checked (ValueError if not valid)."""
        if text == "auto" and self.auto:
            return None
        if self.choices:
            by_word = {spell(v): v for v in self.choices}
            if text not in by_word:
                raise ValueError(f"{self.name} must be one of {', '.join(by_word)}, got {text!r}"
                                 f"{validation.suggestion(text, by_word)}")  # fmt: skip
            return by_word[text]
        try:
            value = self.kind(text)
        except ValueError:
            value = text  # check() says what would be valid
        return self.check(value)

    def describe(self, none: str = "None") -> str:
        """What is valid, in words: ``a whole number from 1 to 8``, ``one of 'log', ...``;
        ``none`` is how None is written (the command line's "auto")."""
        try:
            self.check(_NOT_A_VALUE)
        except ValueError as e:
            what = str(e).split(" must be ", 1)[1].rsplit(", got ", 1)[0]
        return what + (f", or {none} ({self.auto})" if self.auto else "")


_NOT_A_VALUE = object()


def spell(value: Any) -> str:
    """How the command line writes a value: None -> "none", True -> "on", 4 -> "4"."""
    if value is None:
        return "none"
    if value is True or value is False:
        return "on" if value else "off"
    return str(value)


_BIAS = Bias()

#: The table: every option of ``render`` (``bias`` as its three numbers), in --help order.
OPTIONS: tuple[Option, ...] = (
    # the camera view
    Option("width", int, 1280, "image width in pixels", ("raster",), 1, MAX_DIMENSION,
           metavar="W"),
    Option("height", int, 720, "image height in pixels", ("raster",), 1, MAX_DIMENSION,
           metavar="H"),
    Option("samples", int, 1, "MSAA samples per pixel of the camera view: edges are "
           "anti-aliased (each triangle shaded once per pixel, box-resolved); the buffers "
           "stay the pixel centres'", ("raster",),
           choices=(1, 2, 4, 8)),
    Option("threads", int, None, "Numba threads; the result is the same for any count",
           ("raster",), 1, auto="all cores", metavar="N", recorded=False),
    Option("seed", int, 0, "seed of everything random: PCF's Poisson disk, line sampling's "
           "rotations (and softrice render's sushi-bar layout); the same seed gives the same "
           "PNG bytes",
           ("shadows", "obscurance"), 0, metavar="N"),
    # cascaded shadow maps and their comparison lookup
    Option("shadow_filter", str, "pcf", "how a pixel reads the shadow map: none (no shadows), "
           "hard (one depth comparison, stair-stepped edges), pcf (percentage-closer "
           "filtering: many comparisons averaged), vsm (variance shadow maps: two filtered "
           "moments, leaks light where occluders overlap), msm (moment shadow maps: four "
           "moments, leaks much less than vsm), msm16 (msm stored in 16 bits), evsm2 "
           "(exponential vsm: two moments of exp(c depth), leaks less than vsm where occluders "
           "overlap, more where a filter reaches far-behind geometry) or evsm4 "
           "(also the moments of -exp(-c depth))",
           ("shadows",), choices=(None, *SHADOWED)),
    Option("partition", str, "sdsm", "how cascades are fitted: pssm splits the view frustum "
           "by distance, sdsm fits each map tightly around the pixels the camera sees (finer "
           "texels), sheared-sdsm also flattens the ground plane's depth", ("shadows",),
           choices=("pssm", "sdsm", "sheared-sdsm"), applies=("shadow_filter", SHADOWED)),
    Option("cascades", int, 4, "number of shadow maps: more cascades give near objects finer "
           "texels", ("shadows",), 1, 8, applies=("shadow_filter", SHADOWED), metavar="N"),
    Option("shadow_size", int, 1024, "texels per side of each shadow map: larger is sharper "
           "and slower", ("shadows",), 16, 8192, applies=("shadow_filter", SHADOWED),
           auto="the smallest multiple of 64 giving the median pixel of every cascade "
           "shadow_density texels, at most shadow_size_max", metavar="TEXELS"),
    Option("shadow_size_max", int, 2048, "the largest map shadow_size auto may choose",
           ("shadows",), 64, 8192, applies=("shadow_size", ("auto", None)), metavar="TEXELS"),
    Option("shadow_density", float, 16.0, "shadow-map texels per pixel shadow_size auto aims "
           "at (16: one per sample of a 4 x 4 pixel-area truth; below, its RMSE grows)",
           ("shadows",), 0.0, 4096.0, lo_open=True, applies=("shadow_size", ("auto", None)),
           metavar="TEXELS"),
    Option("blend", float, 0.0, "width of the fade between neighbouring cascades, as a "
           "fraction of a cascade (0 = a visible seam)", ("shadows",), 0.0, 0.5,
           applies=("shadow_filter", SHADOWED), metavar="FRACTION"),
    Option("lam", float, 0.5, "split positions from uniform (0) to logarithmic (1)",
           ("shadows",), 0.0, 1.0, applies=("partition", ("pssm",)), metavar="LAMBDA"),
    Option("stabilize", str, "none", "keep the shadow maps' texel grid still while the camera "
           "moves, against shimmer (softrice/shadows/stabilize.py): none, snap (light basis "
           "fixed to the world, boxes snapped to whole texels), quantize (also box sizes in "
           "steps of 2^(1/4)) or full (also hysteresis; pssm: snap on its constant-size "
           "spheres); render also takes False (none), True (full) or a Stabilization",
           ("shadows",), choices=STABILIZATIONS, aliases=((False, "none"), (True, "full")),
           objects=(Stabilization,), applies=("shadow_filter", SHADOWED)),
    Option("splits", str, "log", "logarithmic splits of the visible depth range, adaptive "
           "ones from its histogram, or kmeans (k-means clusters of the samples' log depths: "
           "the best cuts of a histogram, refined by Lloyd iterations)", ("shadows",),
           choices=("log", "adaptive", "kmeans"),
           applies=("partition", ("sdsm", "sheared-sdsm"))),
    Option("balance", str, "depth", "what the adaptive splits share equally: depth (each "
           "cascade the same occupied log-depth ratio) or samples (the same number of pixels; "
           "a crowded depth takes most cascades)", ("shadows",), choices=("depth", "samples"),
           applies=("splits", ("adaptive",))),
    Option("texel_shape", str, "square", "square pads each cascade's box to a square (square "
           "texels; what stabilisation was measured with), rectangular keeps the fitted box, "
           "so the map's texels are the box's width and height over the map size (x and y "
           "then stabilise each on their own)", ("shadows",),
           choices=("square", "rectangular"), applies=("shadow_filter", SHADOWED)),
    Option("pcf_kernel", str, "poisson", "the pattern of comparisons, a Poisson disk or a "
           "square box", ("shadows",), choices=("poisson", "box"),
           applies=("shadow_filter", ("pcf",))),
    Option("pcf_radius", float, 1.5, "kernel radius in texels (softer edges)", ("shadows",),
           0.0, lo_open=True, applies=("shadow_filter", ("pcf",)), metavar="TEXELS"),
    Option("pcf_taps", int, 16, "comparisons per pixel", ("shadows",), 1, 256,
           applies=("shadow_filter", ("pcf",)), metavar="N"),
    Option("pcf_radius_m", float, None, "kernel radius in metres of light space, converted "
           "to texels per cascade (the penumbra keeps its width across cascade seams; at "
           "most 32 texels)", ("shadows",), 0.0, lo_open=True, auto="pcf_radius in texels",
           applies=("shadow_filter", ("pcf",)), metavar="METRES"),
    Option("pcf_tap", str, "point", "what one comparison reads: the texel under it (point) or "
           "the 2x2 texels around it weighted bilinearly (bilinear, a GPU comparison "
           "sampler)", ("shadows",), choices=("point", "bilinear"),
           applies=("shadow_filter", COMPARING)),
    Option("bias_constant", float, _BIAS.constant, "depth bias against shadow acne, in window "
           "depth units (metres with bias_units metres)", ("shadows",), 0.0,
           applies=("shadow_filter", COMPARING), metavar="DEPTH"),
    Option("bias_slope", float, _BIAS.slope, "bias growing with the surface's slope to the "
           "sun, in texels (metres with bias_units metres)", ("shadows",), 0.0,
           applies=("shadow_filter", COMPARING), metavar="TEXELS"),
    Option("bias_normal", float, _BIAS.normal, "normal offset, the lookup point moved off "
           "the surface, in texels or metres (too much detaches shadows: peter panning)",
           ("shadows",), 0.0, applies=("shadow_filter", COMPARING), metavar="TEXELS"),
    Option("bias_receiver_plane", bool, False, "compare each texel against the receiver's "
           "tangent plane at that texel (receiver-plane depth bias; the slope bias then needs "
           "no growth with the kernel)", ("shadows",), choices=(False, True),
           applies=("shadow_filter", COMPARING)),
    Option("bias_normal_grazing", bool, False, "scale the normal offset by 1 - N.L (full at "
           "grazing light, none facing it)", ("shadows",), choices=(False, True),
           applies=("shadow_filter", COMPARING)),
    Option("bias_units", str, "texels", "units of the three biases: texels (constant in window "
           "depth) or metres (all three world lengths, converted per cascade)", ("shadows",),
           choices=("texels", "metres"), applies=("shadow_filter", COMPARING)),
    # filterable moment maps
    Option("shadow_msaa", int, 1, "samples per shadow-map texel, averaged as moments "
           "(anti-aliased shadow edges)", ("moments",), choices=(1, 4, 8),
           applies=("shadow_filter", MOMENTS)),
    Option("shadow_blur", float, 1.0, "Gaussian blur of the moment maps, sigma in texels "
           "(soft edges; wide blurs leak light)", ("moments",), 0.0, 32.0,
           applies=("shadow_filter", MOMENTS), metavar="SIGMA"),
    Option("shadow_blur_m", float, None, "Gaussian blur of the moment maps, sigma in metres "
           "of light space, converted to texels per cascade (at most 32)", ("moments",), 0.0,
           auto="shadow_blur in texels", applies=("shadow_filter", MOMENTS), metavar="METRES"),
    Option("msm_alpha", float, None, "moment bias that keeps the solve stable", ("moments",),
           0.0, 1.0, auto="3e-6, 3e-5 for msm16", applies=("shadow_filter", ("msm", "msm16")),
           metavar="ALPHA"),
    Option("moment_depth_bias", float, 1e-4, "subtracted from a pixel's depth before the "
           "moment lookup", ("moments",), 0.0, applies=("shadow_filter", MOMENTS),
           metavar="DEPTH"),
    Option("vsm_min_variance", float, 1e-5, "smallest variance in Chebyshev's bound",
           ("moments",), 0.0, applies=("shadow_filter", ("vsm",)), metavar="VARIANCE"),
    Option("vsm_bleeding", float, 0.0, "light-bleeding reduction, trades leaks for darker "
           "penumbrae", ("moments",), 0.0, 0.99, applies=("shadow_filter", ("vsm",)),
           metavar="AMOUNT"),
    Option("msm_bound", str, "hamburger", "the moment problem that bounds the shadow: "
           "hamburger (depths anywhere) or hausdorff (depths in [0, 1]: a tighter bound)",
           ("moments",), choices=("hamburger", "hausdorff"),
           applies=("shadow_filter", ("msm", "msm16"))),
    Option("msm_bleeding", float, 0.0, "light-bleeding reduction of msm (visibilities up to "
           "this become 0), trades leaks for darker penumbrae", ("moments",), 0.0, 0.99,
           applies=("shadow_filter", ("msm", "msm16")), metavar="AMOUNT"),
    Option("evsm_exponent", float, 40.0, "exponent c of evsm's positive warp exp(c (2 depth "
           "- 1)): larger leaks less where occluders overlap, more where a filter reaches "
           "far-behind geometry; at most 42, where the squared warp still fits float32",
           ("moments",), 0.0, 42.0, lo_open=True, applies=("shadow_filter", EVSM),
           metavar="C"),
    Option("evsm_negative_exponent", float, 5.0, "exponent of evsm4's negative warp "
           "-exp(-c (2 depth - 1))", ("moments",), 0.0, 42.0, lo_open=True,
           applies=("shadow_filter", ("evsm4",)), metavar="C"),
    Option("evsm_min_variance", float, 1e-8, "smallest depth variance in evsm's bounds, "
           "carried through the warp's slope", ("moments",), 0.0,
           applies=("shadow_filter", EVSM), metavar="VARIANCE"),
    Option("evsm_bleeding", float, 0.0, "light-bleeding reduction of evsm, as vsm's",
           ("moments",), 0.0, 0.99, applies=("shadow_filter", EVSM), metavar="AMOUNT"),
    Option("shadow_fill_empty", int, 0, "empty moment-map texels (the light meets nothing) "
           "within this many texels of a surface take the farthest depth of their nearest "
           "surface texels before the blur, which then spreads no far depths into shadows "
           "(less leaking; 0: off)", ("moments",), 0, 64, auto="as far as the blur reaches",
           applies=("shadow_filter", MOMENTS), metavar="TEXELS"),
    Option("shadow_blur_truncate", float, 3.0, "where the moment maps' Gaussian taps stop, "
           "in sigmas (shorter tails carry fewer far depths: less leaking)", ("moments",),
           0.0, 8.0, lo_open=True, applies=("shadow_filter", MOMENTS), metavar="SIGMAS"),
    # obscurance
    Option("obscurance", str, None, "none, ls (line sampling: exact on average, noisy with few "
           "samples), as (area sampling: mean and spread of the depths under the sphere's "
           "footprint, fast, smooth) or mbvo (moment-based: four depth moments of the "
           "footprint, three depths rebuilt from them)", ("obscurance",),
           choices=(None, "ls", "as", "mbvo")),
    Option("obscurance_radius", float, None, "radius of the sphere in metres (larger: wider, "
           "softer darkening)", ("obscurance",), 0.0, lo_open=True,
           auto="5 % of the median view depth", applies=("obscurance", ("ls", "as", "mbvo")),
           metavar="METRES"),
    Option("obscurance_samples", int, 32, "line samples per pixel; the noise falls as "
           "1/sqrt(samples)", ("obscurance",), 1, 100_000, applies=("obscurance", ("ls",)),
           metavar="N"),
    Option("obscurance_ramp", str, "continuous", "the occupancy of a chord behind a depth: "
           "continuous (its occupied fraction), sphere (the volume fraction of the sphere "
           "behind the depth) or slide (the slide's ramp, which jumps at both chord "
           "ends)", ("obscurance",), choices=("continuous", "slide", "sphere"),
           applies=("obscurance", ("mbvo",))),
    Option("obscurance_remap", str, "hemisphere", "what counts as occluded: hemisphere (the "
           "half ball above the surface, clip(2 O - 1, 0, 1) of the centred ball's O: open "
           "ground is open) or sphere (the talk's ball centred on the surface: open ground "
           "0.5, the ambient term halved everywhere) (softrice/obscurance/hemisphere.py)",
           ("obscurance",), choices=("hemisphere", "sphere"),
           applies=("obscurance", ("ls", "as", "mbvo"))),
    Option("obscurance_blur", float, 0.0, "depth-aware (bilateral) blur of line sampling's "
           "noise, sigma in pixels (0 = none; softrice/obscurance/bilateral.py)",
           ("obscurance",), 0.0, 32.0, applies=("obscurance", ("ls",)), metavar="SIGMA"),
    Option("obscurance_blur_depth", float, 0.02, "the blur's depth tolerance: neighbours "
           "whose view depth differs by more than this share of the pixel's count less",
           ("obscurance",), 0.0, lo_open=True, applies=("obscurance", ("ls",)),
           metavar="SHARE"),
    Option("obscurance_scale", int, 1, "obscurance computed on an image scale times smaller "
           "in each direction (2: half resolution, a quarter of the pixels), from the nearest "
           "depth of each scale x scale block, then brought back by a depth-aware upsample that "
           "never blends across a depth step (softrice/obscurance/upsample.py); the sphere's "
           "radius in metres stays", ("obscurance",), choices=(1, 2, 4),
           applies=("obscurance", ("ls", "as", "mbvo"))),
    # shading
    Option("ambient", float, 0.5, "strength of the sky light, the term that obscurance "
           "darkens (0 = sun only; half the sun's, so contacts show: benchmarks/RESULTS.md)",
           ("shading",), 0.0, metavar="A"),
    Option("exposure", float, 0.8, "brightness multiplier applied before sRGB encoding of "
           "image.png (0.8 against the brighter sky: benchmarks/RESULTS.md)",
           ("shading",), 0.0, metavar="E"),
)  # fmt: skip

#: The table by name.
TABLE: dict[str, Option] = {o.name: o for o in OPTIONS}
#: The table rows that ``render``'s ``bias`` (a ``pcf.Bias``) stands for.
BIAS_OPTIONS = (
    "bias_constant",
    "bias_slope",
    "bias_normal",
    "bias_receiver_plane",
    "bias_normal_grazing",
    "bias_units",
)  # the order of Bias's fields


def defaults() -> dict[str, Any]:
    """Every option's default (``render()``'s), by name.

    Examples
    --------
    >>> defaults()["cascades"]
    4
    """
    return {o.name: o.default for o in OPTIONS}


def applies(values: Mapping[str, Any], name: str) -> bool:
    """Whether option ``name`` matters with the choices in ``values`` (transitively:
    ``lam`` needs pssm, and pssm needs shadows).

    Examples
    --------
    >>> applies({"shadow_filter": "pcf", "partition": "pssm"}, "lam")
    True
    >>> applies({"shadow_filter": None, "partition": "pssm"}, "lam")
    False
    """
    rule = TABLE[name].applies
    if rule is None:
        return True
    decider, used = rule
    return values[decider] in used and applies(values, decider)


def check(values: Mapping[str, Any]) -> dict[str, Any]:
    """Every option checked and completed with its default: a new dict of all options.

    Unknown names, values outside their row and ``shadow_msaa`` above 1 without moment
    maps raise ValueError naming the option and what is valid.

    Examples
    --------
    >>> check({"cascades": 2})["cascades"], check({})["shadow_filter"]
    (2, 'pcf')
    >>> check({"cascade": 2})
    Traceback (most recent call last):
    ValueError: unknown option 'cascade'; valid options: width, height, ...
    """
    validation.known_keys(values, TABLE, "option")
    checked = {o.name: o.check(values.get(o.name, o.default)) for o in OPTIONS}
    if checked["shadow_msaa"] > 1 and checked["shadow_filter"] not in MOMENTS:
        raise ValueError(
            f"shadow_msaa must be 1 unless shadow_filter is one of {', '.join(MOMENTS)}, got "
            f"{checked['shadow_msaa']} with shadow_filter={checked['shadow_filter']!r}"
        )
    return checked


# ---------------------------------------------------------------------------------------------
# the settings of each stage (the fields are table rows; build() fills them)


@dataclass(frozen=True)
class RasterSettings:
    """The camera view: image size, MSAA samples and Numba threads (``raster.py``)."""

    width: int
    height: int
    samples: int
    threads: int | None


@dataclass(frozen=True)
class ShadowSettings:
    """Cascaded shadow maps (``cascades.py``) and their comparison lookup (``pcf.py``).

    ``shadow_filter`` None: no shadow maps (visibility 1 everywhere).
    """

    shadow_filter: str | None
    partition: str
    cascades: int
    shadow_size: int | None
    shadow_size_max: int
    shadow_density: float
    blend: float
    lam: float
    stabilize: str | Stabilization
    splits: str
    balance: str
    texel_shape: str
    pcf_kernel: str
    pcf_radius: float
    pcf_taps: int
    pcf_radius_m: float | None
    pcf_tap: str
    bias_constant: float
    bias_slope: float
    bias_normal: float
    bias_receiver_plane: bool
    bias_normal_grazing: bool
    bias_units: str
    seed: int

    @property
    def bias(self) -> Bias:
        """The depth-comparison biases as a ``pcf.Bias``."""
        return Bias(*(getattr(self, name) for name in BIAS_OPTIONS))

    @property
    def moments(self) -> bool:
        """Whether the filter reads moment maps (vsm, msm, msm16, evsm2, evsm4), not depths."""
        return self.shadow_filter in MOMENTS


@dataclass(frozen=True)
class MomentSettings:
    """Filterable moment maps (``filterable.py``): MSAA, blur and the lookup's biases."""

    shadow_msaa: int
    shadow_blur: float
    shadow_blur_m: float | None
    msm_alpha: float | None
    moment_depth_bias: float
    vsm_min_variance: float
    vsm_bleeding: float
    msm_bound: str
    msm_bleeding: float
    evsm_exponent: float
    evsm_negative_exponent: float
    evsm_min_variance: float
    evsm_bleeding: float
    shadow_fill_empty: int | None
    shadow_blur_truncate: float

    @property
    def evsm_exponents(self) -> tuple[float, float]:
        """EVSM's positive and negative warp exponents."""
        return self.evsm_exponent, self.evsm_negative_exponent


@dataclass(frozen=True)
class ObscuranceSettings:
    """Volumetric obscurance (``softrice/obscurance/``); ``obscurance`` None: none."""

    obscurance: str | None
    obscurance_radius: float | None
    obscurance_samples: int
    obscurance_ramp: str
    obscurance_remap: str
    obscurance_blur: float
    obscurance_blur_depth: float
    obscurance_scale: int
    seed: int


@dataclass(frozen=True)
class ShadingSettings:
    """Deferred shading (``deferred.py``): sky strength and the PNG's exposure."""

    ambient: float
    exposure: float


@dataclass(frozen=True)
class Settings:
    """The checked settings of one frame, one part per stage (see :func:`build`)."""

    raster: RasterSettings
    shadows: ShadowSettings
    moments: MomentSettings
    obscurance: ObscuranceSettings
    shading: ShadingSettings

    def values(self) -> dict[str, Any]:
        """Every option by name (the flat form ``build`` takes)."""
        parts = (self.raster, self.shadows, self.moments, self.obscurance, self.shading)
        return {f.name: getattr(p, f.name) for p in parts for f in fields(p)}

    def record(self) -> dict[str, Any]:
        """The options ``frame.json`` keeps (all but ``threads``), in table order, as JSON
        values (an object such as a ``Stabilization`` as the dict of its fields)."""
        values = self.values()
        return {o.name: _plain(values[o.name]) for o in OPTIONS if o.recorded}


def _plain(value: Any) -> Any:
    return dataclasses.asdict(value) if dataclasses.is_dataclass(value) else value


#: Stage name -> its settings class (the field names are table rows).
STAGE_SETTINGS: dict[str, type] = {
    "raster": RasterSettings,
    "shadows": ShadowSettings,
    "moments": MomentSettings,
    "obscurance": ObscuranceSettings,
    "shading": ShadingSettings,
}


def build(values: Mapping[str, Any] | None = None, **more: Any) -> Settings:
    """Checked :class:`Settings` from option values (missing ones take their default).

    Parameters
    ----------
    values, **more
        Option values by table name (``bias`` as ``bias_constant``, ``bias_slope``,
        ``bias_normal``); ``more`` wins over ``values``.

    Returns
    -------
    Settings
        One frozen dataclass per stage.

    Raises
    ------
    ValueError
        An unknown name or a value outside its row (one line naming it and what is valid).

    Examples
    --------
    >>> s = build(shadow_filter="msm", cascades=2)
    >>> s.shadows.cascades, s.moments.shadow_blur, s.obscurance.obscurance
    (2, 1.0, None)
    """
    checked = check({**(values or {}), **more})

    def part(stage: str) -> Any:
        cls = STAGE_SETTINGS[stage]
        return cls(**{f.name: checked[f.name] for f in fields(cls)})

    return Settings(*(part(stage) for stage in STAGE_SETTINGS))


# ---------------------------------------------------------------------------------------------
# presets and the defaults rule

#: Named settings of ``render`` (its keyword arguments), from the speed/accuracy measurements
#: of ``softrice tradeoff`` (see README, "Recommended settings"). "balanced" is what
#: ``softrice render`` starts from: SDSM + MBVO. Every preset stabilises its cascades
#: (``stabilize="full"``: in the motion family shimmer falls about tenfold on a strafe for
#: no measurable error on a still frame). fast and balanced take ``shadow_size="auto"`` up to
#: the measured size: the same maps from 320x180 up, smaller ones for tiny images; accurate
#: keeps 4096² (auto would cost it error at 320x180; benchmarks/RESULTS.md, "Start-up,
#: memory and load").
PRESETS: dict[str, dict[str, Any]] = {
    # the quickest on the fronts with pixel-area RMSE <= 0.15 and obscurance RMSE <= 0.05
    # (the quiet report of 2026-12-17 22:14: sheared SDSM 3 x 1024², 79 ms, 0.130; MBVO at half
    # resolution, 60 ms, 0.0257; the report's quarter resolution stair-steps silhouettes)
    "fast": {
        "partition": "sheared-sdsm", "cascades": 3, "shadow_size": "auto", "shadow_size_max": 1024,
        "shadow_filter": "hard",
        "stabilize": "full", "obscurance": "mbvo", "obscurance_ramp": "sphere",
        "obscurance_scale": 2,
    },
    # the knee of each front between fast and accurate (obscurance: full resolution, better
    # than the knee's half resolution against both truths; README, "Recommended settings")
    "balanced": {
        "partition": "sdsm", "cascades": 3, "shadow_size": "auto", "shadow_size_max": 2048,
        "shadow_filter": "hard",
        "stabilize": "full", "obscurance": "mbvo", "obscurance_ramp": "sphere",
    },
    # the lowest errors of the sweep
    "accurate": {
        "partition": "sdsm", "cascades": 4, "shadow_size": 4096, "shadow_filter": "hard",
        "stabilize": "full", "obscurance": "ls", "obscurance_samples": 1000,
    },
}  # fmt: skip
#: The preset ``softrice render`` starts from.
CLI_PRESET = "balanced"


def check_presets(presets: Mapping[str, Mapping[str, Any]]) -> None:
    """Raise ValueError unless every preset holds valid ``render`` keywords of the table
    (no ``bias``: ``render`` takes it as a ``pcf.Bias``, the table as three numbers).

    Examples
    --------
    >>> check_presets({"mine": {"cascades": 9}})
    Traceback (most recent call last):
    ValueError: preset 'mine': cascades must be a whole number from 1 to 8, got 9
    """
    for name, values in presets.items():
        if set(values) & {"bias", *BIAS_OPTIONS}:
            raise ValueError(f"preset {name!r} must not set bias (give it to render directly)")
        try:
            check(values)
        except ValueError as e:
            raise ValueError(f"preset {name!r}: {e}") from None


check_presets(PRESETS)


def preset_differences(name: str = CLI_PRESET) -> dict[str, tuple[Any, Any]]:
    """Option -> (``render()``'s default, the preset's value), where they differ.

    Examples
    --------
    >>> preset_differences("balanced")["obscurance"]
    (None, 'mbvo')
    """
    return {k: (TABLE[k].default, v) for k, v in PRESETS[name].items() if v != TABLE[k].default}


def _defaults_rule() -> str:
    changes = ", ".join(f"{k}={a!r} (softrice render: {b!r})"
                        for k, (a, b) in preset_differences().items())  # fmt: skip
    return (
        f"softrice render starts from the {CLI_PRESET!r} preset; render() keeps each "
        f"technique's plainest default and differs from it only in {changes}. "
        f"render(scene, **PRESETS[{CLI_PRESET!r}]) renders what softrice render does."
    )


#: Where ``render()``'s defaults and ``softrice render``'s differ, in one sentence (both
#: ``render``'s docstring and ``softrice render --help`` print it).
DEFAULTS_RULE: str = _defaults_rule()


# ---------------------------------------------------------------------------------------------
# documentation


def _kind_text(o: Option) -> str:
    kinds = [{int: "int", float: "float", str: "str", bool: "bool"}[o.kind]]
    kinds += sorted({type(alias).__name__ for alias, _ in o.aliases})
    kinds += [t.__name__ for t in o.objects] + (["None"] if o.auto or None in o.choices else [])
    return ", ".join(kinds[:-1]) + " or " + kinds[-1] if len(kinds) > 1 else kinds[0]


def used_with(o: Option) -> tuple[str, tuple] | None:
    """(option, values) that make ``o`` matter, or None if it always does (an option that
    only needs shadows or obscurance at all counts as always: its value None says it)."""
    if o.applies is None:
        return None
    decider, used = o.applies
    everything_but_none = tuple(v for v in TABLE[decider].choices if v is not None)
    return None if used == everything_but_none else o.applies


def _applies_text(o: Option) -> str:
    rule = used_with(o)
    if rule is None:
        return ""
    decider, used = rule
    return f" Used only when {decider} is {' or '.join(repr(v) for v in used)}."


def numpydoc_parameters(indent: str = "    ") -> str:
    """The numpydoc ``Parameters`` entries of every option (``bias`` as one ``pcf.Bias``).

    Examples
    --------
    >>> print(numpydoc_parameters("").splitlines()[0])
    width : int, default 1280
    """
    import textwrap

    lines = []
    for o in OPTIONS:
        if o.name in BIAS_OPTIONS[1:]:
            continue
        if o.name == "bias_constant":
            head = "bias : pcf.Bias or None, default None"
            text = (f"Depth-comparison biases; None: Bias() = constant {_BIAS.constant:g} "
                    f"(window depth), slope {_BIAS.slope:g} and normal offset "
                    f"{_BIAS.normal:g} (texels); receiver_plane, normal_grazing and "
                    f"units as the bias_* rows of the table.{_applies_text(o)}")  # fmt: skip
        else:
            head = f"{o.name} : {_kind_text(o)}, default {o.default!r}"
            text = f"{o.help[0].upper()}{o.help[1:]}. Valid: {o.describe()}.{_applies_text(o)}"
        lines.append(indent + head)
        body = indent + " " * 4
        lines += textwrap.wrap(text, 96 - len(indent), initial_indent=body,
                               subsequent_indent=body, break_on_hyphens=False)  # fmt: skip
    return "\n".join(lines)
