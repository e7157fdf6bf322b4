# %% [markdown]
# # Lesson 16 — The deferred pipeline, end to end
#
# One `softrice.render` of the sushi bar followed through the buffers it keeps: the
# visibility buffer and G-buffer (lessons 01-02), the cascades and shadow maps (03-08), the
# light visibility (09-12), the obscurance (13-15), and the shading that combines them:
#
# $$c = \rho \left( a\, s\, (1 - o) + E \max(0, n \cdot l)\, v \right)$$
#
# with albedo $\rho$, ambient $a$ and sky colour $s$, obscurance $o$, the sun's radiance
# $E$, and visibility $v$. The obscurance $o$ is the occupied share of the half ball above
# the surface (0 on open ground, step 4), and the defaults are ambient $a = 0.5$ and an
# exposure of 0.8. Where the time goes is `frame.timings` (seconds per stage; `softrice
# render` writes it to `frame.json` as `timings_s`) and
# [benchmarks/RESULTS.md](../benchmarks/RESULTS.md).

# %%
import numpy as np
from _figures import crop, grid
from _runtime import start

import softrice as sr
from softrice import images
from softrice.deferred import shade, to_display
from softrice.obscurance.hemisphere import hemisphere_remap
from softrice.obscurance.mbvo import mbvo
from softrice.views import contact_sheet, display_image, frame_views, tile_size

L = start("16_deferred", width=640, height=360)
scene = sr.builtin_scene("sushi-bar")
frame = sr.render(scene, L.width, L.height, partition="sdsm", cascades=4,
                  shadow_size=256 if L.small else 1024, obscurance="mbvo")  # fmt: skip
g, light = frame.gbuffer, scene.light

# %% [markdown]
# ## Step 1 — The buffers of one frame
#
# `Frame` keeps every intermediate: the G-buffer, the cascade of every pixel, the
# visibility from the shadow maps, and the obscurance. We show them as `softrice render
# --views` writes them (`softrice.views`), each with its key: view depth white near, the
# cascades in Petroff's colours, obscurance as $1 - o$ (white where open).

# %%
keep = ("albedo", "normal", "view_depth", "cascade", "visibility", "obscurance")
buffers = {k: v for k, v in frame_views(frame).items() if k in keep}
L.show(contact_sheet(buffers, tile_size(L.width, L.height), columns=3), "buffers")

# %% [markdown]
# ## Step 2 — The shading formula, term by term
#
# We recompute the image from the buffers in float64 and compare it with the frame's:
# the sky term is dimmed by the obscurance, the sun's term by $n \cdot l$ and the shadow.

# %%
ambient, exposure = frame.settings["ambient"], frame.settings["exposure"]
n_dot_l = np.clip(g.normal.astype(np.float64) @ np.asarray(light.to_light), 0.0, None)
sun = np.asarray(light.color, np.float64) * light.intensity
sky = ambient * (1.0 - frame.obscurance.astype(np.float64))
direct = n_dot_l * frame.visibility.astype(np.float64)
by_hand = g.albedo * (sky[..., None] + direct[..., None] * sun)
m = g.mask
L.say(f"max |formula - frame.image| = {np.abs(by_hand[m] - frame.image[m]).max():.1e}")
shown = {"sky term a (1 - o)": sky, "sun term max(0, n.l) v": direct,
         "albedo": images.albedo_to_rgb(g.albedo),
         "formula, by hand": to_display(by_hand.astype(np.float32), exposure, images.BACKGROUND),
         "frame.image": display_image(frame)}  # fmt: skip
L.show(grid(shown, columns=3, cmap="gray", vmin=0, vmax=1), "terms")

# %% [markdown]
# ## Step 3 — Shadows and obscurance, on and off
#
# `deferred.shade` with and without each term. Obscurance only touches the sky term, so it
# matters most where the sun does not reach: we measure how much light it takes away in
# the shadows and in the sun. The last panel is what it takes: the display luma without it
# minus with it (shadows on), under the cups, along the counter and around the stools.

# %%
variants = {
    "shadows + obscurance": (frame.visibility, frame.obscurance),
    "shadows only": (frame.visibility, None),
    "obscurance only": (None, frame.obscurance),
    "neither": (None, None),
}
shaded = {name: shade(g, light, v, o, ambient=ambient) for name, (v, o) in variants.items()}
luminance = {k: images.linear_to_srgb(c).mean(axis=-1) for k, c in shaded.items()}
shadowed, lit = m & (frame.visibility < 0.5), m & (frame.visibility >= 0.5)
for where, mask in {"in shadow": shadowed, "in the sun": lit}.items():
    loss = (
        1 - luminance["shadows + obscurance"][mask].mean() / luminance["shadows only"][mask].mean()
    )
    L.say(f"obscurance takes {100 * loss:.1f} % of the brightness {where}")
pictures = {k: to_display(c, exposure, images.BACKGROUND) for k, c in shaded.items()}
luma = {k: p @ [0.2126, 0.7152, 0.0722] for k, p in pictures.items()}
taken = np.where(m, luma["shadows only"] - luma["shadows + obscurance"], np.nan)
pictures["luma taken by obscurance"] = taken
bar = "display luma taken (0.1 or more: top)"
L.show(grid(pictures, columns=3, cmap="magma", vmin=0, vmax=0.1, colorbar=bar), "on_off", key=True)

# %% [markdown]
# ## Step 4 — Which half of the sphere
#
# The talk's sphere is centred on the surface, so open ground has half of it below and gets
# $o = 1/2$: obscurance then mostly dims the whole image. Counting only the half ball above
# the tangent plane (the hemisphere of Zhukov, Iones & Kronin's *obscurances*, 1998, and of
# screen-space AO since) is $o_h = \mathrm{clip}(2o - 1, 0, 1)$ when the solid below is thick
# (`obscurance.hemisphere`, `render`'s default). Left: the talk (sphere, ambient 0.25,
# exposure 1); right: the default (half ball, ambient 0.5, exposure 0.8); below, the same
# without obscurance, cropped on the stools. In the left column the two pictures differ mostly in
# brightness; in the right one the darkening sits around the stools' feet and in the
# creases. We print how much obscurance changes the luma at contact pixels ($o_h > 0.2$)
# against the image's mean change. These contacts are where the half ball's own estimate
# is high, so both ratios come out large (about 4.5 and 10 at 640 x 360).
# `benchmarks/obscurance_contact.py --part image` picks its contacts from a ray-traced
# truth instead (320 x 180), pixels the estimate may miss, and finds 1.8 times with the
# sphere and 3.0 with the half ball: a smaller ratio, the same order.

# %%
o_sphere = mbvo(g.view_depth, frame.settings["obscurance_radius"], scene.camera.fov_y)
o_half = hemisphere_remap(o_sphere)  # = frame.obscurance
L.say(f"open ground (median o): sphere {np.nanmedian(o_sphere):.2f}, half ball "
      f"{np.nanmedian(o_half):.2f}")  # fmt: skip
talk = {"with": (o_sphere, 0.25, 1.0), "without": (None, 0.125, 1.0)}  # same open-ground light
ours = {"with": (o_half, ambient, exposure), "without": (None, ambient, exposure)}
sheet, ratio, contact = {}, {}, m & (np.nan_to_num(o_half) > 0.2)
stools = (int(0.75 * L.height), int(0.78 * L.width))
for name, rows in (("sphere (talk)", talk), ("half ball (default)", ours)):
    luma = {}
    for k, (o, a, e) in rows.items():
        rgb = to_display(shade(g, light, frame.visibility, o, ambient=a), e, images.BACKGROUND)
        luma[k] = rgb @ [0.2126, 0.7152, 0.0722]
        sheet[f"{name}, {k} obscurance"] = crop(rgb, stools, (L.height // 2, L.width // 3))
    change = np.abs(luma["with"] - luma["without"])
    ratio[name] = change[contact].mean() / change[m].mean()
    L.say(f"{name}: |luma change| at contacts {change[contact].mean():.4f}, "
          f"{ratio[name]:.1f} x the image's mean")  # fmt: skip
order = [k for k in sheet if "with " in k] + [k for k in sheet if "without" in k]
L.show(grid({k: sheet[k] for k in order}, columns=2), "half_ball")

# %% [markdown]
# ## Step 5 — Anti-aliased edges (MSAA)
#
# `samples=4` rasterizes coverage at 4 points per pixel (the rotated grid of lesson 01's
# rasterizer) but shades each triangle once per pixel, then box-resolves: an edge pixel
# blends the surfaces in steps of 1/4. Only geometric edges soften; the shadow edge stays a
# staircase, since shading (and its one shadow lookup) is per pixel: filtering the shadow
# map (lessons 03, 09-11) is what smooths it. The cost is a second raster pass plus shading
# the edge fragments: 1.10-1.28 x the frame time at 1280 x 720 (`benchmarks/antialias.py`).

# %%
kw = dict(partition="sdsm", cascades=2, shadow_size=256 if L.small else 1024)
aliased = sr.render(scene, L.width, L.height, samples=1, **kw)
resolved = sr.render(scene, L.width, L.height, samples=4, **kw)
edge = (resolved.raster.triangle != aliased.gbuffer.triangle[None]).any(axis=0)
L.say(f"edge pixels (a sample sees another triangle): {edge.sum()} of {edge.size} "
      f"({100 * edge.mean():.1f} %)")  # fmt: skip
centre = (int(0.6 * L.height), int(0.64 * L.width))  # a stool's rim against the floor
crops = {f"{name}, enlarged": crop(display_image(f), centre, (L.height // 12, L.width // 13))
         for name, f in (("1 sample", aliased), ("4 samples, resolved", resolved))}  # fmt: skip
L.show(grid(crops), "msaa")
