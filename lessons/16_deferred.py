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
# $E$, and visibility $v$. Where the time goes is `softrice render --timings` and
# [benchmarks/RESULTS.md](../benchmarks/RESULTS.md).

# %%
import numpy as np
from _figures import grid
from _runtime import start

import softrice as sr
from softrice import images
from softrice.deferred import shade, to_display
from softrice.views import cascade_to_rgb, display_image

L = start("16_deferred", width=640, height=360)
scene = sr.builtin_scene("sushi-bar")
frame = sr.render(scene, L.width, L.height, partition="sdsm", cascades=4,
                  shadow_size=256 if L.small else 1024, obscurance="mbvo")  # fmt: skip
g, light = frame.gbuffer, scene.light

# %% [markdown]
# ## Step 1 — The buffers of one frame
#
# `Frame` keeps every intermediate: the G-buffer, the cascade of every pixel, the
# visibility from the shadow maps, and the obscurance.

# %%
with np.errstate(invalid="ignore", divide="ignore"):
    log_depth = np.log(g.view_depth)
shown = {"albedo": images.albedo_to_rgb(g.albedo), "normal": images.normals_to_rgb(g.normal),
         "log view depth": log_depth, "cascade": cascade_to_rgb(frame.cascade),
         "visibility v": frame.visibility, "obscurance o": frame.obscurance}  # fmt: skip
L.show(grid(shown, columns=3, cmap="gray"), "buffers")

# %% [markdown]
# ## Step 2 — The shading formula, term by term
#
# We recompute the image from the buffers in float64 and compare it with the frame's:
# the sky term is dimmed by the obscurance, the sun's term by $n \cdot l$ and the shadow.

# %%
ambient = float(frame.settings.get("ambient", 0.25))
n_dot_l = np.clip(g.normal.astype(np.float64) @ np.asarray(light.to_light), 0.0, None)
sun = np.asarray(light.color, np.float64) * light.intensity
sky = ambient * (1.0 - frame.obscurance.astype(np.float64))
direct = n_dot_l * frame.visibility.astype(np.float64)
by_hand = g.albedo * (sky[..., None] + direct[..., None] * sun)
m = g.mask
L.say(f"max |formula - frame.image| = {np.abs(by_hand[m] - frame.image[m]).max():.1e}")
shown = {"sky term a (1 - o)": sky, "sun term max(0, n.l) v": direct,
         "albedo": images.albedo_to_rgb(g.albedo),
         "formula, by hand": to_display(by_hand.astype(np.float32), background=images.BACKGROUND),
         "frame.image": display_image(frame)}  # fmt: skip
L.show(grid(shown, columns=3, cmap="gray", vmin=0, vmax=1), "terms")

# %% [markdown]
# ## Step 3 — Shadows and obscurance, on and off
#
# `deferred.shade` with and without each term. Obscurance only touches the sky term, so it
# matters most where the sun does not reach: we measure how much light it takes away in
# the shadows and in the sun.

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
pictures = {k: to_display(c, background=images.BACKGROUND) for k, c in shaded.items()}
L.show(grid(pictures, columns=2), "on_off", key=True)
