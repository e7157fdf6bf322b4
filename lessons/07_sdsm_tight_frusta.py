# %% [markdown]
# # Lesson 07 — Light-space frusta: PSSM vs SDSM
#
# Each cascade's shadow map is an orthographic light frustum: an axis-aligned box in light
# space (lesson 04). PSSM fits it around a *slice of the camera frustum*, whatever is
# visible in it; SDSM fits it around the partition's *visible samples* (lesson 06). The seed
# talk draws both sets of boxes side by side (slide 2.8); here they are, with what the tight
# fit buys: smaller texels, fewer casters, fewer wrong pixels.

# %%
import matplotlib.pyplot as plt
import numpy as np
from _figures import boxes, chart, finish, grid
from _runtime import start

import softrice as sr
from softrice import images, reference
from softrice.shadows.cascades import fill_fraction
from softrice.shadows.lightspace import to_light_space
from softrice.views import CASCADE_COLOURS, cascade_to_rgb

L = start("07_sdsm_tight_frusta", width=640, height=360)
scene = sr.builtin_scene("sushi-bar")
m, size = 4, 128 if L.small else 1024
frames = {p: sr.render(scene, L.width, L.height, partition=p, cascades=m, shadow_size=size,
                       shadow_filter="hard") for p in ("pssm", "sdsm")}  # fmt: skip
colours = [tuple(c) for c in CASCADE_COLOURS[:m]]

# %% [markdown]
# ## Step 1 — The frusta from the sun, side by side
#
# The dots are the G-buffer points the camera sees, in the frame's light space, coloured
# by their cascade; the rectangles are each cascade's box `(lo, hi)` in x and y. PSSM's
# boxes enclose whole frustum slices, most of which is empty air or hidden; SDSM's hug the
# samples, so the same 1024² texels cover a far smaller area.

# %%
fig, axes = plt.subplots(1, 2, figsize=(9.6, 3.8), dpi=100, sharey=True)
area = {}
for ax, (name, f) in zip(axes, frames.items(), strict=True):
    g, sh = f.gbuffer, f.shadows
    p = to_light_space(g.position[g.mask], sh.light_view)
    ax.scatter(p[:, 0], p[:, 1], s=0.3, c=cascade_to_rgb(f.cascade[g.mask]))
    used = [c for c in sh.cascades if not c.skipped]
    boxes(ax, [(c.lo, c.hi) for c in used], [colours[c.index] for c in used], fill=0.05)
    area[name] = [float(np.prod((c.hi - c.lo)[:2])) if not c.skipped else np.nan
                  for c in sh.cascades]  # fmt: skip
    ax.set_title(f"{name.upper()}: box areas " + ", ".join(f"{a:.3g}" for a in area[name])
                 + " m²", fontsize=9)  # fmt: skip
    ax.set_xlabel("light-space x (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.autoscale_view()
axes[0].set_ylabel("light-space y (m)")
ratio = np.array(area["sdsm"]) / np.array(area["pssm"])
L.say(f"SDSM box area / PSSM box area per cascade: {np.round(ratio, 4)}")
L.show(finish(fig), "frusta", key=True)

# %% [markdown]
# ## Step 2 — The depth extent
#
# Seen from the side (light-space x against z, the sun is up), each box also has a depth
# range: its far face behind the deepest sample, its near face pulled back toward the sun
# until it holds every triangle that can cast a shadow into it. A shorter depth range gives
# the stored depths more precision.

# %%
fig, axes = plt.subplots(1, 2, figsize=(9.6, 3.4), dpi=100, sharey=True)
for ax, (name, f) in zip(axes, frames.items(), strict=True):
    used = [c for c in f.shadows.cascades if not c.skipped]
    boxes(ax, [(c.lo[[0, 2]], c.hi[[0, 2]]) for c in used], [colours[c.index] for c in used])
    ax.autoscale_view()
    ax.set_title(f"{name.upper()}: depth ranges " + ", ".join(
        f"{c.depth_range:.0f}" for c in used) + " m", fontsize=9)  # fmt: skip
    ax.set_xlabel("light-space x (m)")
axes[0].set_ylabel("light-space z (m), toward the sun")
L.show(finish(fig), "depth_extent")

# %% [markdown]
# ## Step 3 — Casters kept after culling
#
# A triangle is drawn into a cascade only if its light-space box overlaps the cascade's box
# in x and y and lies in front of its far face (`Cascade.casters`). Tighter boxes keep fewer
# of the scene's triangles, so each map renders faster.

# %%
series = {name.upper(): [c.casters.size for c in f.shadows.cascades]
          for name, f in frames.items()}  # fmt: skip
L.say(f"triangles in the scene: {scene.triangle_count:,}; kept per cascade: {series}")
L.show(chart(range(m), series, "cascade", "casters drawn", logy=True), "casters")

# %% [markdown]
# ## Step 4 — Shadows against the truth
#
# Both frames' visibility next to the ray-traced truth (`reference.ray_traced_visibility`).
# The error of many more settings is in [benchmarks/RESULTS.md](../benchmarks/RESULTS.md).

# %%
truth = reference.ray_traced_visibility(scene, frames["sdsm"].gbuffer)
shown = {"ray-traced truth": truth}
for name, f in frames.items():
    wrong = reference.visibility_disagreement(f.visibility, truth)
    shown[f"{name.upper()}: {100 * wrong:.2f} % of pixels wrong"] = f.visibility
    L.say(f"{name}: disagrees with the truth on {100 * wrong:.2f} % of pixels")
L.show(grid(shown, cmap="gray"), "visibility")

# %% [markdown]
# ## Step 5 — Square or rectangular texels
#
# SDSM's tight box is rarely square. With `texel_shape="square"` (the default) it is padded
# to a square, so texels are square in world space but part of the map covers nothing a
# pixel reads; `"rectangular"` stretches the map over the box itself, with texels longer
# one way than the other (the biases use the longer edge). `cascades.fill_fraction` is the
# share of each map the box of samples covers: at 4 x 1024² on the sushi bar, 41, 75, 39
# and 29 % square against 98.8 % rectangular (what is left is the 3-texel filter margin).
# Below: cascade 0's map both ways (white = near the sun).

# %%
frames["sdsm, rectangular"] = sr.render(scene, L.width, L.height, partition="sdsm", cascades=m,
                                        shadow_size=size, shadow_filter="hard",
                                        texel_shape="rectangular")  # fmt: skip
fill, shown = {}, {}
for name in ("sdsm", "sdsm, rectangular"):
    f = frames[name]
    fill[name] = fill_fraction(f.gbuffer, f.shadows)
    L.say(f"{name:18s} map fill per cascade: {np.round(100 * fill[name], 1)} %")
    depth0 = f.shadows.cascades[0].depth
    shown[f"{name}: cascade 0 fills {100 * fill[name][0]:.0f} %"] = images.depth_to_grey(depth0)
L.show(grid(shown), "texel_shape")
