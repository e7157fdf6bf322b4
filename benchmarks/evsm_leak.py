"""Where EVSM2's leak on the sushi bar comes from: softrice's lookup against a port of MJP's
Shadows sample's, and each candidate difference on its own.

The sushi bar at ``--size`` with SDSM, ``--cascades`` maps of ``--map``² texels, blur sigma 0
and 1 texels, scored on the ``leak`` metric of ``softrice tradeoff`` (truly shadowed pixels
facing the sun, more than ``EDGE_RADIUS`` px from a true shadow edge, visibility >= 0.5) and
its mirror, false shadow (truly lit, visibility < 0.5). Part 1, one row per variant on the
same cascades:

- softrice's EVSM2 (``evsm.evsm_visibility``, exponent 40, floor ``1e-8 (2 c w)^2``);
- a port of MJP's ``SampleShadowMapEVSM`` (``tests/peer_evsm.py``: exponents clamped per
  format, the floor ``(VSMBias 0.01 c w)^2`` with its default VSMBias 0.01, no per-cascade
  scaling);
- the per-cascade scaling of MJP's later samples (Baking Lab's ``GetEVSMExponents``: the
  exponents divided by the cascade's depth scale relative to cascade 0, clamped to 42), and
  the opposite (the same warp per metre as cascade 0);
- float64 moments instead of float32, the floor 0, exponents 5 to 42;
- VSM with softrice's floor 1e-5 and MJP's 1e-4;
- softrice's EVSM2, MJP's and VSM with the blur of MJP's sample instead, a box of 3² or 5²
  texels (variance 2/3 and 2 texels², the Gaussian's is 1) without far tails.

Part 2, at blur 1: the pixels where EVSM2 leaks and VSM does not, and the reverse, how many
of them each cascade holds, with each pixel's filter footprint rebuilt from the raw
shadow-map depths (the Gaussian taps times the bilinear weights, in float64): the fraction
of the footprint at or behind the fragment (what a perfect filterable lookup returns), the
largest depth behind the fragment, how many hold an empty texel (depth 1: the light met
nothing), the float64 bounds (a check that the breakdown reproduces the lookups) and EVSM2's
bound with the empty texels left out.

Part 3: VSM, EVSM2, EVSM4 and MSM with and without ``fill_empty`` (empty texels filled from
the nearest surface, ``filterable.fill_empty_texels``, as far as the blur and the bilinear
fetch reach) and, blurred, with the Gaussian's taps cut at 3 or 2 sigmas
(``blur_truncate``), with every error of the tradeoff's shadows rows (pixel-area and soft
truths too).

Usage::

    .venv/bin/python benchmarks/evsm_leak.py --size 320x180 --map 512 --cascades 2
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from peer_evsm import VSM_BIAS, peer_evsm  # noqa: E402

import softrice as sr  # noqa: E402
from softrice.reference import shadow_edge_mask  # noqa: E402
from softrice.shadows import evsm, filtering, vsm  # noqa: E402
from softrice.shadows.cascades import CascadeSet, build_cascades  # noqa: E402
from softrice.shadows.filterable import (  # noqa: E402
    footprint_reach,
    moment_map,
    moment_visibility,
    render_moment_maps,
    sample_cascade,
)
from softrice.tools.tradeoff.shadows import view_errors  # noqa: E402
from softrice.tools.tradeoff.sweep import (  # noqa: E402
    EDGE_RADIUS,
    MSM_DEPTH_BIAS,
    Sweep,
    View,
    camera_view,
)

SOFTRICE = "softrice evsm2 (c 40, floor 1e-8)"
MJP = "MJP's lookup ported (c 40, VSMBias 0.01)"
BOXED = (SOFTRICE, MJP, "vsm (floor 1e-5)")  # the rows also run with a box blur


@dataclass
class LeakView:
    """The frame, its truth and the pixels each metric counts."""

    gbuffer: object
    shadows: CascadeSet
    facing: np.ndarray  # (H, W) the surface faces the sun (the lookup's own test)
    shadowed: np.ndarray  # counted by the leak metric
    lit: np.ndarray  # counted by the false-shadow metric


def leak_view(view: View, cascades: int, size: int) -> LeakView:
    """The counted pixels of the camera view and its SDSM cascades."""
    away = ~shadow_edge_mask(view.truth, EDGE_RADIUS) & view.facing
    shadows = build_cascades(view.scene, view.gbuffer, view.aspect, "sdsm", cascades, size)
    to_light = -np.asarray(view.scene.light.direction, np.float64)
    normal = view.gbuffer.normal.astype(np.float64)
    facing = normal @ (to_light / np.linalg.norm(to_light)) > 0
    truth = view.truth
    return LeakView(view.gbuffer, shadows, facing, away & (truth < 0.5), away & (truth >= 0.5))


def evsm2_moments(samples: np.ndarray, c: float, sigma: float, dtype) -> np.ndarray:
    """(S, H, W) depths -> (H, W, 2) blurred EVSM2 moments, kept in float32 or float64."""
    if dtype == np.float32:
        return moment_map(samples, "evsm2", sigma, (c, 5.0))
    b = evsm.moments(samples, c, 5.0, components=2, dtype=np.float64).mean(axis=0)
    return filtering.gaussian_blur(b, sigma) if sigma > 0 else b


def frame_visibility(
    view: LeakView, sigma: float, exponent_of, lookup, dtype=np.float32, box: int = 0
):
    """(H, W) visibility: per cascade, moments with ``exponent_of(cascade)``, blurred with a
    Gaussian of ``sigma`` or (``box`` > 0) a (2 box + 1)² box as MJP's sample, ``lookup``."""
    out = np.zeros(view.facing.shape)
    for cascade in view.shadows.cascades:
        sel = view.shadows.index == cascade.index
        if cascade.skipped or not sel.any():
            continue
        samples = cascade.depth if cascade.depth.ndim == 3 else cascade.depth[None]
        c = exponent_of(cascade)
        if isinstance(lookup, str) and lookup.startswith("vsm"):
            cascade.moments = moment_map(samples, "vsm", sigma)
        else:
            cascade.moments = evsm2_moments(samples, c, sigma, dtype)
        if box:
            cascade.moments = filtering.box_blur(cascade.moments, box)
        b, z_f = sample_cascade(view.gbuffer, cascade, sel, MSM_DEPTH_BIAS)
        out[sel] = np.clip(_lookup(lookup, b, z_f, c), 0.0, 1.0)
    return np.where(view.facing, out, 0.0)


def _lookup(lookup, b, z_f, c):
    """One of the variants' lookups on interpolated moments."""
    if lookup == "vsm":
        return vsm.vsm_visibility(b, z_f, 1e-5)
    if lookup == "vsm mjp floor":
        return vsm.vsm_visibility(b, z_f, VSM_BIAS * 0.01)  # MJP's VSM floor
    if lookup == "mjp":
        return peer_evsm(b, z_f, c)
    return evsm.evsm_visibility(b, z_f, c, 5.0, lookup)  # a number: softrice's floor


def variants(view: LeakView) -> list[tuple[str, object, object, object]]:
    """(name, exponent of a cascade, lookup, moment dtype) of every row of part 1."""
    ranges = [c.depth_range for c in view.shadows.cascades]
    top = evsm.MAX_EXPONENT["float32"]
    rows = [
        (SOFTRICE, lambda c: 40.0, 1e-8, np.float32),
        (MJP, lambda c: 40.0, "mjp", np.float32),
        ("MJP + exponents x depth range / cascade 0's",
         lambda c: min(40.0 * c.depth_range / ranges[0], top), "mjp", np.float32),
        ("MJP + exponents x cascade 0's / depth range",
         lambda c: min(40.0 * ranges[0] / c.depth_range, top), "mjp", np.float32),
        ("softrice evsm2, float64 moments", lambda c: 40.0, 1e-8, np.float64),
        ("softrice evsm2, floor 0", lambda c: 40.0, 0.0, np.float32),
    ]  # fmt: skip
    for c in (5.0, 10.0, 20.0, 30.0, 42.0):
        rows.append((f"softrice evsm2, c {c:g}", lambda _, c=c: c, 1e-8, np.float32))
    rows.append(("vsm (floor 1e-5)", lambda c: 0.0, "vsm", np.float32))
    rows.append(("vsm, MJP's floor 1e-4", lambda c: 0.0, "vsm mjp floor", np.float32))
    return rows


def footprint(cascade, point: np.ndarray, weights_1d: np.ndarray):
    """The raw depths and weights (Gaussian taps x bilinear) one lookup averages, and z_f."""
    size_v, size_u = cascade.depth.shape[-2:]
    depth = cascade.depth if cascade.depth.ndim == 2 else cascade.depth[0]
    clip = np.asarray(cascade.matrix, np.float64) @ np.append(point, 1.0)
    x = (clip[0] / clip[3] + 1.0) * 0.5 * size_u - 0.5
    y = (1.0 - clip[1] / clip[3]) * 0.5 * size_v - 0.5
    z_f = (clip[2] / clip[3] + 1.0) * 0.5 - MSM_DEPTH_BIAS
    i0, j0 = min(max(int(np.floor(y)), 0), size_v - 1), min(max(int(np.floor(x)), 0), size_u - 1)
    fy, fx = y - np.floor(y), x - np.floor(x)
    r = (len(weights_1d) - 1) // 2
    taps = np.arange(-r, r + 1)
    depths, weights = [], []
    for di, wy in ((0, 1.0 - fy), (1, fy)):
        for dj, wx in ((0, 1.0 - fx), (1, fx)):
            rows = np.clip(min(i0 + di, size_v - 1) + taps, 0, size_v - 1)
            cols = np.clip(min(j0 + dj, size_u - 1) + taps, 0, size_u - 1)
            depths.append(depth[np.ix_(rows, cols)].ravel())
            weights.append((wy * wx * np.outer(weights_1d, weights_1d)).ravel())
    return np.concatenate(depths).astype(np.float64), np.concatenate(weights), z_f


def _evsm2(z: np.ndarray, w: np.ndarray, z_f: float) -> float:
    """softrice's EVSM2 bound of the depths ``z`` with weights ``w`` (renormalized), float64."""
    b = (w / w.sum()) @ evsm.moments(z, 40.0, 5.0, 2, np.float64)
    return float(evsm.evsm_visibility(b, z_f, 40.0, 5.0, 1e-8))


def breakdown(view: LeakView, mask: np.ndarray, sigma: float, frame_evsm2: np.ndarray):
    """Footprint statistics of the pixels ``mask`` (means over them; the depth: median), and
    the largest difference between the footprint's EVSM2 bound and the frame's lookup."""
    taps = filtering.gaussian_kernel(sigma, None)
    stats = []
    for r, col in np.argwhere(mask):
        cascade = view.shadows.cascades[view.shadows.index[r, col]]
        z, w, z_f = footprint(cascade, view.gbuffer.position[r, col].astype(np.float64), taps)
        occupied = z < 1.0
        stats.append([
            w[z >= z_f].sum(), z.max() - z_f, (~occupied).any(),
            float(vsm.vsm_visibility(w @ vsm.moments(z, np.float64), z_f, 1e-5)),
            _evsm2(z, w, z_f), _evsm2(z[occupied], w[occupied], z_f) if occupied.any() else 1.0,
        ])  # fmt: skip
    s = np.array(stats, np.float64).reshape(-1, 6)
    keys = ("footprint lit", "deepest behind z_f", "with an empty texel", "vsm", "evsm2",
            "evsm2 without empty texels")  # fmt: skip
    out = {k: float(np.median(s[:, i]) if i == 1 else s[:, i].mean()) for i, k in enumerate(keys)}
    return out, float(np.abs(s[:, 4] - frame_evsm2[mask]).max()) if len(s) else 0.0


def fill_table(view: View, shadows: CascadeSet) -> None:
    """Part 3: each moment filter with and without the empty-texel fill and, blurred, with
    the Gaussian cut at 3 (the default) or 2 sigmas: every error."""
    keys = ("area_rmse", "disagree", "leak", "false_shadow", "soft_rmse")
    print("\n| technique | blur | blur_truncate | fill_empty | pixel-area RMSE | disagree | leak "
          "| false shadow | soft RMSE |\n|" + " --- |" * 9)  # fmt: skip
    light = view.scene.light.direction
    for technique in ("vsm", "evsm2", "evsm4", "msm"):
        for sigma, truncate in ((0.0, 3.0), (1.0, 3.0), (1.0, 2.0)):
            for fill in (0, footprint_reach(sigma, truncate)):
                render_moment_maps(shadows, technique, sigma, fill_empty=fill,
                                   blur_truncate=truncate)  # fmt: skip
                vis = moment_visibility(view.gbuffer, shadows, light, technique,
                                        depth_bias=MSM_DEPTH_BIAS)  # fmt: skip
                e = view_errors(vis, view)
                cells = " | ".join(f"{e[k]:.4f}" for k in keys)
                print(f"| {technique} | {sigma:g} | {truncate:g} | {fill} | {cells} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", default="320x180", help="camera WxH")
    parser.add_argument("--map", type=int, default=512, help="shadow-map texels per side")
    parser.add_argument("--cascades", type=int, default=2)
    args = parser.parse_args()
    width, height = (int(v) for v in args.size.split("x"))
    sweep = Sweep.quick(width, height, reps=1, partitions=(), pcf=(), families=("shadows",),
                        moment_filters=("vsm",))  # fmt: skip
    camera = camera_view(sr.builtin_scene("sushi-bar"), sweep)
    view = leak_view(camera, args.cascades, args.map)
    n_dark, n_lit = int(view.shadowed.sum()), int(view.lit.sum())
    ranges = ", ".join(f"{c.depth_range:.2f}" for c in view.shadows.cascades)
    print(f"sushi bar {width}x{height}, SDSM {args.cascades} x {args.map}² (light-space depth "
          f"ranges {ranges} m); {n_dark} shadowed and {n_lit} lit pixels counted")  # fmt: skip
    print("| variant | blur | leak | false shadow |\n| --- | --- | --- | --- |")
    vis = {}
    for sigma in (0.0, 1.0):
        for name, exponent_of, lookup, dtype in variants(view):
            v = frame_visibility(view, sigma, exponent_of, lookup, dtype)
            vis[name, sigma] = v
            leak, dark = (view.shadowed & (v >= 0.5)).sum(), (view.lit & (v < 0.5)).sum()
            print(f"| {name} | {sigma:g} | {leak / n_dark:.4f} ({leak}) | {dark / n_lit:.4f} |")
    for box in (1, 2):  # MJP's kernel shape: (2 box + 1)² texels of equal weight
        for name, exponent_of, lookup, dtype in [r for r in variants(view) if r[0] in BOXED]:
            v = frame_visibility(view, 0.0, exponent_of, lookup, dtype, box)
            leak, dark = (view.shadowed & (v >= 0.5)).sum(), (view.lit & (v < 0.5)).sum()
            print(f"| {name} | box {2 * box + 1}² | {leak / n_dark:.4f} ({leak}) "
                  f"| {dark / n_lit:.4f} |")  # fmt: skip
    leaks = {k: view.shadowed & (v >= 0.5) for k, v in vis.items()}
    ours, mjp = leaks[SOFTRICE, 1.0], leaks[MJP, 1.0]
    print(f"\nblur 1: pixels whose leak differs between softrice and MJP's port: "
          f"{(ours ^ mjp).sum()}")  # fmt: skip
    leak_vsm = leaks["vsm (floor 1e-5)", 1.0]
    print("| blur 1 pixels | n | by cascade | footprint lit | deepest behind z_f (median) "
          "| with an empty texel | vsm | evsm2 | evsm2 without empty texels |\n|"
          + " --- |" * 9)  # fmt: skip
    worst = 0.0
    groups = {"evsm2 leaks, vsm not": ours & ~leak_vsm, "vsm leaks, evsm2 not": leak_vsm & ~ours,
              "both leak": ours & leak_vsm}  # fmt: skip
    for name, mask in groups.items():
        s, diff = breakdown(view, mask, 1.0, vis[SOFTRICE, 1.0])
        worst = max(worst, diff)
        cells = " | ".join(f"{x:.3f}" for x in s.values())
        n_cascades = len(view.shadows.cascades)
        split = " / ".join(
            str(n) for n in np.bincount(view.shadows.index[mask], minlength=n_cascades)
        )
        print(f"| {name} | {int(mask.sum())} | {split} | {cells} |")
    print(f"largest |footprint evsm2 - frame evsm2| over those pixels: {worst:.2e}")
    fill_table(camera, view.shadows)


if __name__ == "__main__":
    main()
