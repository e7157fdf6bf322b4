# %% [markdown]
# # Lesson 06 — SDSM: the min/max reduction
#
# Sample distribution shadow maps (Lauritzen, Salvi & Lefohn, I3D 2011; slides 2.4-2.7) fit
# the cascades to the depths the camera really sees, not to its near and far planes. The
# tool is a *reduction*: a pyramid of 2x2 min/max passes over the depth buffer, the GPU's
# way to find the smallest and largest of a million values in a few passes.

# %%
import matplotlib.pyplot as plt
import numpy as np
from _figures import boxes, finish, grid
from _runtime import start

import softrice as sr
from softrice.shadows import lightspace, reduce, splits
from softrice.views import CASCADE_COLOURS, cascade_to_rgb

L = start("06_sdsm_reduction", width=640, height=360)
scene = sr.builtin_scene("sushi-bar")
camera, m = scene.camera, 4
g = sr.render(scene, L.width, L.height, shadow_filter=None).gbuffer
depth = g.view_depth  # NaN where no surface

# %% [markdown]
# ## Step 1 — Reduction 1-4
#
# Level $k$ holds, for each $2^k \times 2^k$ block of pixels, the minimum and the maximum of
# its depths (empty pixels are skipped). Level 1 by hand is four strided views and an
# `fmin`; `reduce.minmax_pyramid` builds every level. The last level is one texel:
# $[z_{min}, z_{max}]$ of everything on screen.

# %%
levels = reduce.minmax_pyramid(depth)
h2, w2 = depth.shape[0] // 2 * 2, depth.shape[1] // 2 * 2
a, b, c, d = (depth[r:h2:2, q:w2:2] for r in (0, 1) for q in (0, 1))  # the 2x2 blocks
level1 = np.fmin(np.fmin(a, b), np.fmin(c, d))  # fmin skips NaN (empty) unless both are
z_min, z_max = float(levels[-1].min[0, 0]), float(levels[-1].max[0, 0])
L.say(f"{len(levels)} levels; z_min = {z_min:.3f} m, z_max = {z_max:.1f} m "
      f"(camera near {camera.near} m, far {camera.far} m)")  # fmt: skip
shown = {f"reduction {k}: min of {2**k}x{2**k}": np.log(levels[k].min) for k in (1, 2, 3, 4)}
shown |= {f"reduction {k}: max of {2**k}x{2**k}": np.log(levels[k].max) for k in (1, 2, 3, 4)}
L.show(grid(shown, columns=4, cmap="viridis", colorbar="log view depth (m)"), "reduction",
       key=True)  # fmt: skip

# %% [markdown]
# ## Step 2 — Splits over what is seen
#
# SDSM's log splits use $[z_{min}, z_{max}]$ instead of $[n, f]$:
# $C_i = z_{min} (z_{max}/z_{min})^{i/m}$. The adaptive variant (`sdsm_adaptive_splits`)
# also skips depth ranges with no samples. The histogram is how many pixels see each depth.

# %%
pssm = splits.practical_splits(camera.near, camera.far, m, 0.5)
sdsm = splits.sdsm_log_splits(z_min, z_max, m)
adaptive = splits.sdsm_adaptive_splits(depth, m).splits
fig, ax = plt.subplots(figsize=(6.4, 3.2), dpi=100)
ax.hist(depth[np.isfinite(depth)], bins=np.geomspace(camera.near, camera.far, 80), color="0.7")
for k, (name, c) in enumerate({"PSSM lam 0.5": pssm, "SDSM log": sdsm,
                                "SDSM adaptive": adaptive}.items()):  # fmt: skip
    ax.vlines(c, 0, ax.get_ylim()[1] * (1 - 0.1 * k), colors=f"C{k}", label=name)
ax.set_xscale("log")
ax.set_xlabel("view depth (m)")
ax.set_ylabel("pixels")
ax.legend(fontsize=8)
L.say(f"SDSM log splits: {np.round(sdsm, 2)} m")
L.show(finish(fig), "splits")

# %% [markdown]
# ## Step 3 — Tight partition boxes (slide 2.6)
#
# Per partition, the light-space AABB of *its samples* (`reduce.partition_bounds`, another
# reduction) replaces the box around the whole frustum slice. Seen from the sun (lesson 04),
# the boxes hug the bar the camera sees.

# %%
basis = lightspace.light_basis(scene.light.direction, camera.forward, camera.up)
points = lightspace.to_light_space(g.position.reshape(-1, 3), basis).reshape(g.position.shape)
part = splits.partition_index(depth, sdsm)
lo, hi, count = reduce.partition_bounds(points, part, m)
fig, ax = plt.subplots(figsize=(6.4, 3.6), dpi=100)
seen = part >= 0
ax.scatter(points[seen][:, 0], points[seen][:, 1], s=0.3, c=cascade_to_rgb(part[seen]))
kept = [k for k in range(m) if count[k]]
boxes(ax, [(lo[k], hi[k]) for k in kept], [tuple(CASCADE_COLOURS[k]) for k in kept], fill=0)
ax.set_aspect("equal")
ax.set_xlabel("light-space x (m)")
L.show(finish(fig, "the samples of each partition, from the sun, and their boxes"), "boxes")

# %% [markdown]
# ## Step 4 — SDSM against PSSM
#
# The same four maps of the same size, fitted two ways. `texel_density` (lesson 05) measures
# what the tighter boxes buy: shadow-map texels per screen pixel.

# %%
shown = {}
for partition in ("pssm", "sdsm"):
    f = sr.render(scene, L.width, L.height, partition=partition, cascades=m, shadow_filter="hard",
                  shadow_size=128 if L.small else 1024)  # fmt: skip
    median = float(np.nanmedian(sr.cascades.texel_density(f.gbuffer, f.shadows)))
    shown[f"{partition.upper()}: median {median:.2g} texels / pixel"] = cascade_to_rgb(f.cascade)
    L.say(f"{partition}: splits {np.round(f.shadows.splits, 2)}, median {median:.3g} texels/px")
L.show(grid(shown), "sdsm_vs_pssm")

# %% [markdown]
# ## Step 5 — K-means of log depth
#
# The SDSM paper also clusters the samples: k-means on $x = \log z$, minimising
# $\sum (x - \mu_{c(x)})^2$ with one cluster a cascade (`splits.sdsm_kmeans_splits`,
# `splits="kmeans"`). On the sushi bar it puts its splits where the pixels crowd, the first
# metres, and halves the objective of the log splits (17 434 against 35 898 at 640 x 360).
# The objective is about pixels, not the far cascade's depth ratio (25 for k-means, 4.3 for
# log), and the ray-traced truths prefer the log splits here: pixel-area RMSE 0.137 against
# 0.124 at 4 x 1024² (docs/techniques.md). Each picture colours a pixel by its cascade
# (blue the nearest).

# %%
z = depth[np.isfinite(depth)]
schemes = {"log": sdsm, "adaptive": adaptive, "kmeans": splits.sdsm_kmeans_splits(z, m).splits}
cost, by_scheme = {}, {}
for name, s in schemes.items():
    cost[name] = splits.kmeans_cost(np.log(z), splits.partition_index(z, s))
    L.say(f"{name:8s} splits {np.round(s, 2)} m, k-means objective {cost[name]:,.0f}, "
          f"last ratio {s[-1] / s[-2]:.1f}")  # fmt: skip
    cascade = cascade_to_rgb(splits.partition_index(depth, s))
    by_scheme[f"{name}: objective {cost[name]:,.0f}"] = cascade
L.show(grid(by_scheme), "kmeans")
