"""Stable cascades: shadow maps whose texel grid does not crawl when the camera moves.

Every frame re-fits the cascades (``cascades.py``). If the new box's texel grid lands a
fraction of a texel away from the last one, or its texels change size, or the light basis
turns with the camera, the same shadow edge is rasterized onto other texels: its stair steps
crawl and flicker along the receivers (*shimmer*), although nothing in the scene moved. The
usual cures (Valient, "Stable Rendering of Cascaded Shadow Maps", ShaderX6, 2008; Pettineo,
"A Sampling of Shadow Techniques", 2013, https://therealmjp.github.io/posts/shadow-maps/),
each one a switch of :class:`Stabilization`:

* ``fixed_basis``: light space from world axes (``cascades.fixed_light_basis``) instead of
  the camera's projected forward, so a camera turn does not turn the texel grid. (Without
  it the other steps still hold the grid while the camera only translates, as a strafe
  does; docs/techniques.md, "Stabilising SDSM", measures both bases.)
* ``snap``: the box's corner moved by less than a texel onto whole texels of light space,
  so a translated box has the same grid.
* ``quantize``: the box's half-width rounded up to the next power of ``quantize`` (say
  2^(1/4)), so the texel size only changes in steps; a box whose size is fixed anyway
  (stabilised PSSM bounds a sphere of constant radius) does not need it.
* ``hysteresis``: keep the previous frame's box size while it still covers the needed box
  and is at most ``1 + hysteresis`` times larger, so a size near a step does not flip
  between two steps frame after frame.

With rectangular texels (``texel_shape="rectangular"``) the box has two half-widths, and
``quantize``, ``hysteresis`` and ``snap`` act on each axis on its own: each texel edge still
changes only in steps, and while it holds, the snap keeps that axis's grid fixed.

The price is resolution: a quantized box is up to ``quantize`` times wider than the tight
one (its texel density falls by up to ``quantize^2``), hysteresis keeps a box that may be
too large by ``1 + hysteresis``, and a fixed basis lines the partitions up with the world
rather than the view, so boxes are less tight. ``softrice tradeoff``'s motion family
measures both sides (texel density and shimmer, ``softrice.motion``). Lesson 05 shows PSSM
with and without stabilisation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from softrice import validation

#: What ``stabilize`` names mean (``build_cascades(stabilize=...)``).
NAMES = ("none", "snap", "quantize", "full")


@dataclass(frozen=True)
class Stabilization:
    """Which stabilisation steps a cascade fit takes (see the module docstring).

    Parameters
    ----------
    fixed_basis : bool
        Light basis from world axes instead of the camera's forward.
    snap : bool
        Box corners on whole texels of light space.
    quantize : float
        Ratio (> 1) between allowed box sizes; 0 leaves sizes free.
    hysteresis : float
        Relative slack (>= 0) before a box shrinks to a smaller size; 0 = none.

    Examples
    --------
    >>> Stabilization.named("full", "sdsm")
    Stabilization(fixed_basis=True, snap=True, quantize=1.189207115002721, hysteresis=0.25)
    >>> Stabilization.named(True, "pssm")  # PSSM's sphere has a constant size already
    Stabilization(fixed_basis=True, snap=True, quantize=0.0, hysteresis=0.0)
    """

    fixed_basis: bool = False
    snap: bool = False
    quantize: float = 0.0
    hysteresis: float = 0.0

    def __post_init__(self) -> None:
        if not (self.quantize == 0.0 or (math.isfinite(self.quantize) and self.quantize > 1.0)):
            raise ValueError(f"quantize must be 0 (off) or a ratio > 1, got {self.quantize!r}")
        validation.number(self.hysteresis, "hysteresis", 0.0)

    @property
    def active(self) -> bool:
        return self.fixed_basis or self.snap or self.quantize > 0.0 or self.hysteresis > 0.0

    @classmethod
    def named(cls, stabilize: bool | str | Stabilization, partition: str) -> Stabilization:
        """The steps of ``stabilize`` (False/"none", "snap", "quantize", True/"full").

        ``True`` is ``"full"``: for PSSM a fixed basis and snapping (its bounding sphere
        has a constant size), for SDSM also quantized sizes (ratio 2^(1/4)) with 25 %
        hysteresis. ``"snap"`` is a fixed basis and snapping only; ``"quantize"`` adds the
        size steps without hysteresis.
        """
        if isinstance(stabilize, Stabilization):
            return stabilize
        name = {False: "none", True: "full"}.get(stabilize, stabilize)  # type: ignore[arg-type]
        if name not in NAMES:
            valid = ", ".join(repr(n) for n in NAMES)
            raise ValueError(f"stabilize must be True, False or one of {valid}, got {stabilize!r}")
        if name == "none":
            return cls()
        if name == "snap" or partition == "pssm":
            return cls(fixed_basis=True, snap=True)
        if name == "quantize":
            return cls(fixed_basis=True, snap=True, quantize=2.0**0.25)
        return cls(fixed_basis=True, snap=True, quantize=2.0**0.25, hysteresis=0.25)


def quantized_half(half: float, ratio: float) -> float:
    """The smallest power of ``ratio`` that is >= ``half`` (``ratio`` > 1).

    Examples
    --------
    >>> quantized_half(3.0, 2.0), quantized_half(4.0, 2.0), quantized_half(0.3, 2.0)
    (4.0, 4.0, 0.5)
    """
    k = math.ceil(math.log(half) / math.log(ratio) - 1e-12)
    return float(ratio**k)


def snap(lo: np.ndarray, hi: np.ndarray, size: int,
         square: bool = True) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """Move the x/y box by less than a texel so its corner sits on the texel grid.

    ``square``: the box is square and x's texel edge serves both axes; otherwise each axis
    snaps to its own texel edge ``(hi - lo) / size``.

    Examples
    --------
    >>> lo, hi = snap(np.array([0.3, 1.7, 0.0]), np.array([4.3, 5.7, 1.0]), 4)
    >>> lo.tolist(), hi.tolist()
    ([0.0, 1.0, 0.0], [4.0, 5.0, 1.0])
    >>> lo, hi = snap(np.array([0.3, 1.7, 0.0]), np.array([4.3, 3.7, 1.0]), 4, square=False)
    >>> lo.tolist(), hi.tolist()
    ([0.0, 1.5, 0.0], [4.0, 3.5, 1.0])
    """
    texel = (hi[0] - lo[0]) / size if square else (hi[:2] - lo[:2]) / size
    shift = lo[:2] - np.floor(lo[:2] / texel) * texel
    lo, hi = lo.copy(), hi.copy()
    lo[:2] -= shift
    hi[:2] -= shift
    return lo, hi


def _stable_half(half: float, steps: Stabilization, before: float | None) -> float:
    """One half-width after quantization and hysteresis (``before``: last frame's)."""
    if steps.quantize:
        half = quantized_half(half, steps.quantize)
    if steps.hysteresis and before is not None:
        if half <= before <= half * (1.0 + steps.hysteresis) * (1.0 + 1e-12):
            half = before
    return half


def stable_box(
    lo: np.ndarray,
    hi: np.ndarray,
    size: int,
    steps: Stabilization,
    previous: tuple[np.ndarray, np.ndarray] | None = None,
    *,
    square: bool = True,
) -> tuple[np.ndarray, np.ndarray]:
    """The x/y box ``[lo, hi]`` after the size and grid steps of ``steps``.

    A square box (``square``, ``cascades.pad_box``) has one half-width, x's; a rectangular
    one (``texel_shape="rectangular"``) quantizes, keeps (hysteresis) and snaps each axis's
    half-width on its own, so each axis's texel edge changes only in steps and the snap
    has a fixed grid per axis while the size holds.

    Parameters
    ----------
    lo, hi : (3,) ndarray
        A light-space box with room for the snap (``cascades.pad_box``); z is kept.
    size : int
        Shadow-map texels across.
    steps : Stabilization
        Which steps to take.
    previous : tuple of (3,) ndarray, optional
        The same cascade's box in the previous frame (for ``hysteresis``).
    square : bool, optional
        The box is square (one half-width for both axes) or rectangular.

    Returns
    -------
    lo, hi : (3,) ndarray
        A box containing the input's x/y box, centred on it before snapping.

    Examples
    --------
    >>> steps = Stabilization(snap=True, quantize=2.0)
    >>> lo, hi = stable_box(np.array([0.2, 0.2, 0.0]), np.array([3.2, 3.2, 1.0]), 8, steps)
    >>> lo.tolist(), hi.tolist()
    ([-0.5, -0.5, 0.0], [3.5, 3.5, 1.0])
    >>> lo, hi = stable_box(np.array([0.2, 0.2, 0.0]), np.array([3.2, 1.2, 1.0]), 8, steps,
    ...                     square=False)
    >>> lo.tolist(), hi.tolist()
    ([-0.5, 0.125, 0.0], [3.5, 1.125, 1.0])
    """
    axes = (0,) if square else (0, 1)
    half = {a: 0.5 * float(hi[a] - lo[a]) for a in axes}
    new = {}
    for a in axes:
        before = None if previous is None else 0.5 * float(previous[1][a] - previous[0][a])
        new[a] = _stable_half(half[a], steps, before)
    if new != half:
        centre = 0.5 * (lo[:2] + hi[:2])
        lo, hi = lo.copy(), hi.copy()
        widths = np.array([new[0], new[0]] if square else [new[0], new[1]])
        lo[:2], hi[:2] = centre - widths, centre + widths
    return snap(lo, hi, size, square) if steps.snap else (lo, hi)
