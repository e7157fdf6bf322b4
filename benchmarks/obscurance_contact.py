"""Obscurance that reads: the centred sphere against the hemisphere remap, and what each does
to the image where things touch.

Part ``truth``: the sushi bar's view depth (``render``'s default radius, 5 % of the median
view depth) goes through every technique; each is scored

* as the talk's centred sphere (``obscurance_remap="sphere"``) against the world truth of
  the whole ball (``reference.world_obscurance``), and
* through the remap ``clip(2 O - 1, 0, 1)`` (``"hemisphere"``) against the world truth of the
  half ball on the side of the normal (``world_obscurance(..., hemisphere=True)``).

The world truths are Monte Carlo estimates, computed at two seeds W1, W2; a technique T scores
``sqrt(mean((T - W1)(T - W2)))`` (the truth's noise drops out) and the mean error
``mean(T - (W1 + W2) / 2)``. The row "screen truth" is ``reference.exhaustive_obscurance``
(the depth-buffer model's exact value): its world error is the model's own.

Part ``image``: what obscurance changes in the image, on the *contact* pixels (the world
hemisphere truth, mean of the two seeds, above ``--contact``: the crease under a cup, around a
stool's foot) and on all covered pixels. Luminance is the Rec. 709 luma of the sRGB-encoded
``image.png`` values (``deferred.to_display``), in [0, 1]. *Before* is the talk's sphere at
the old ambient 0.25 against no obscurance at half that ambient (the same open-ground
brightness: what is left is the contact darkening), exposure 1; *after* is the remap at each
``--after`` ambient and exposure against no obscurance at the same. "clipped" is the share of
covered pixels that reach white. Both renders use the balanced preset's shadows and
MBVO (``--technique`` changes it).

Part ``blur``: line sampling with 16 and 64 samples against the screen truth, without and
with the bilateral blur (``obscurance/bilateral.py``) at sigma 1 and 2 px and five depth
tolerances; the RMSE is the root of the mean MSE over the pattern seeds 0-3.

Usage::

    python benchmarks/obscurance_contact.py --width 320 --height 180 --markdown
    python benchmarks/obscurance_contact.py --part blur --markdown
    python benchmarks/obscurance_contact.py --part image --after 0.5:0.8 --out /tmp/c

Results: benchmarks/RESULTS.md ("Obscurance that reads").
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import format_table  # noqa: E402

import softrice as sr  # noqa: E402
from softrice.deferred import to_display  # noqa: E402
from softrice.obscurance import default_radius  # noqa: E402
from softrice.obscurance.area_sampling import area_sampling  # noqa: E402
from softrice.obscurance.bilateral import bilateral_blur  # noqa: E402
from softrice.obscurance.hemisphere import hemisphere_remap  # noqa: E402
from softrice.obscurance.line_sampling import line_sampling  # noqa: E402
from softrice.obscurance.mbvo import mbvo  # noqa: E402
from softrice.reference import exhaustive_obscurance, world_obscurance  # noqa: E402

OLD_AMBIENT = 0.25
SEEDS = (101, 202)


def techniques(depth, radius, fov):
    return [
        ("ls 64", lambda: line_sampling(depth, radius, fov, samples=64)),
        ("ls 64 + bilateral 2 px", lambda: bilateral_blur(
            line_sampling(depth, radius, fov, samples=64), depth, 2.0)),
        ("ls 1000", lambda: line_sampling(depth, radius, fov, samples=1000)),
        ("as", lambda: area_sampling(depth, radius, fov)),
        ("mbvo continuous", lambda: mbvo(depth, radius, fov)),
        ("mbvo sphere", lambda: mbvo(depth, radius, fov, ramp="sphere")),
    ]  # fmt: skip


def world_score(o, w1, w2):
    """(RMSE with the truth's noise removed, mean error) over pixels where all are defined."""
    keep = np.isfinite(o) & np.isfinite(w1) & np.isfinite(w2)
    t = np.asarray(o, np.float64)[keep]
    a, b = t - w1[keep], t - w2[keep]
    return math.sqrt(max(float(np.mean(a * b)), 0.0)), float(np.mean(0.5 * (a + b)))


def truths(scene, gbuffer, radius, rays):
    whole = [world_obscurance(scene, gbuffer, radius, samples=rays, seed=s) for s in SEEDS]
    half = [world_obscurance(scene, gbuffer, radius, samples=rays, seed=s, hemisphere=True)
            for s in SEEDS]  # fmt: skip
    return whole, half


def truth_part(args, scene, frame, whole, half) -> None:
    depth, fov = frame.gbuffer.view_depth, scene.camera.fov_y
    radius = default_radius(depth)
    rows = [("screen truth", lambda: exhaustive_obscurance(depth, radius, fov)),
            *techniques(depth, radius, fov)]  # fmt: skip
    head = ["technique", "sphere RMSE", "sphere mean err", "hemisphere RMSE",
            "hemisphere mean err"]  # fmt: skip
    body = []
    for name, fn in rows:
        o = fn()
        r_s, m_s = world_score(o, *whole)
        r_h, m_h = world_score(hemisphere_remap(o), *half)
        body.append([name, f"{r_s:.4f}", f"{m_s:+.4f}", f"{r_h:.4f}", f"{m_h:+.4f}"])
    print(f"sushi bar {args.width}x{args.height}, radius {radius:.4f} m, world truths "
          f"{args.rays} rays per pixel at seeds {SEEDS}")  # fmt: skip
    print(format_table(head, body, args.markdown))


def luma(frame, exposure):
    rgb = to_display(frame.image, exposure)
    return rgb @ np.array([0.2126, 0.7152, 0.0722])


def image_part(args, scene, half) -> None:
    size = (args.width, args.height)
    preset = {**sr.pipeline.PRESETS["balanced"], "obscurance": args.technique}
    none = {**preset, "obscurance": None}
    old = {"ambient": OLD_AMBIENT, "exposure": 1.0}
    before = sr.render(scene, *size, **preset, obscurance_remap="sphere", **old)
    pairs = [(f"before: sphere, ambient {OLD_AMBIENT} vs none, ambient {OLD_AMBIENT / 2}, "
              "exposure 1", before, sr.render(scene, *size, **none, ambient=OLD_AMBIENT / 2,
                                              exposure=1.0)),
             (f"before: sphere vs none, both ambient {OLD_AMBIENT}, exposure 1 (the dimming)",
              before, sr.render(scene, *size, **none, **old))]  # fmt: skip
    for after in args.after:
        a, e = (float(x) for x in after.split(":"))
        pairs.append((f"after: hemisphere vs none, ambient {a:g}, exposure {e:g}",
                      sr.render(scene, *size, **preset, obscurance_remap="hemisphere", ambient=a,
                                exposure=e),
                      sr.render(scene, *size, **none, ambient=a, exposure=e)))  # fmt: skip
    covered = before.gbuffer.mask
    h = (half[0] + half[1]) / 2
    contact = covered & (np.nan_to_num(h) > args.contact)
    head = [
        "comparison",
        "mean |dL| contact",
        "mean |dL| all",
        "contact / all",
        "mean L",
        "clipped %",
    ]
    body = []
    for name, a, b in pairs:
        la, lb = luma(a, a.settings["exposure"]), luma(b, b.settings["exposure"])
        d = np.abs(la - lb)
        c, w = float(np.mean(d[contact])), float(np.mean(d[covered]))
        white = float(np.mean((a.image * a.settings["exposure"])[covered].max(axis=-1) >= 1.0))
        body.append([name, f"{c:.4f}", f"{w:.4f}", f"{c / w:.1f}", f"{np.mean(la[covered]):.3f}",
                     f"{100 * white:.1f}"])  # fmt: skip
    print(f"{args.technique}; contact pixels: world hemisphere truth > {args.contact}: "
          f"{int(contact.sum())} of {int(covered.sum())} covered")  # fmt: skip
    print(format_table(head, body, args.markdown))
    if args.out:
        for k, (_, with_o, without) in enumerate(pairs):
            with_o.save(Path(args.out) / f"{k}_obscurance")
            without.save(Path(args.out) / f"{k}_none")
        print(f"frames written to {args.out}/K_obscurance and K_none, K the row")


def blur_part(args, scene, frame) -> None:
    """Line sampling's RMSE against the screen truth (root of the mean MSE over seeds 0-3)
    with the bilateral blur at each sigma and depth tolerance."""
    depth, fov = frame.gbuffer.view_depth, scene.camera.fov_y
    radius = default_radius(depth)
    screen = exhaustive_obscurance(depth, radius, fov)
    keep = ~np.isnan(screen)

    def rmse(outs):
        return math.sqrt(np.mean([np.mean((o[keep] - screen[keep]) ** 2) for o in outs]))

    taus = (0.005, 0.01, 0.02, 0.05, 0.2)
    body = []
    for n in (16, 64):
        raw = [line_sampling(depth, radius, fov, samples=n, seed=s) for s in range(4)]
        body.append([f"ls {n}", "none", *[f"{rmse(raw):.4f}"] * len(taus)])
        for sigma in (1.0, 2.0):
            body.append([f"ls {n}", f"{sigma:g} px", *[
                f"{rmse([bilateral_blur(o, depth, sigma, tau) for o in raw]):.4f}"
                for tau in taus]])  # fmt: skip
    print(format_table(["technique", "blur", *[f"tau {t:g}" for t in taus]], body, args.markdown))


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--part", choices=("truth", "image", "blur", "both"), default="both")
    p.add_argument("--width", type=int, default=320)
    p.add_argument("--height", type=int, default=180)
    p.add_argument("--rays", type=int, default=64, help="world-truth rays per pixel")
    p.add_argument(
        "--after",
        nargs="+",
        default=["0.25:1", "0.4:1", "0.5:1", "0.5:0.8"],
        help="the ambient:exposure pairs of 'after'",
    )
    p.add_argument("--contact", type=float, default=0.2, help="contact: hemisphere truth above")
    p.add_argument("--technique", default="mbvo", choices=("ls", "as", "mbvo"))
    p.add_argument("--out", default="", help="write the three frames' PNGs here")
    p.add_argument("--markdown", action="store_true")
    args = p.parse_args(argv)
    scene = sr.builtin_scene("sushi-bar")
    frame = sr.render(scene, args.width, args.height, shadow_filter=None, obscurance=None)
    if args.part == "blur":
        return blur_part(args, scene, frame)
    radius = default_radius(frame.gbuffer.view_depth)
    whole, half = truths(scene, frame.gbuffer, radius, args.rays)
    if args.part in ("truth", "both"):
        truth_part(args, scene, frame, whole, half)
    if args.part in ("image", "both"):
        image_part(args, scene, half)


if __name__ == "__main__":
    main()
