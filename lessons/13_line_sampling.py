# %% [markdown]
# # Lesson 13 — Volumetric obscurance by line sampling
#
# Volumetric obscurance (Loos & Sloan, *Volumetric obscurance*, I3D 2010; seed part 3) is
# the occupied fraction of a sphere of radius $R$ around the visible point: "where there
# is much geometry, there is much shadow". Line sampling reads the depth buffer at points
# $p_k$ of the sphere's screen disk; each point stands for the chord through the sphere
# behind it, of half-length $v_k = \sqrt{1 - |p_k|^2}\,R$, and contributes the occupied
# part $f_k$ of that chord (behind the depth buffer):
#
# $$O = \frac{\sum_k v_k f_k}{\sum_k v_k}, \qquad
#   f_k = \mathrm{clamp}\!\left(\frac{d + v_k - z_k}{2 v_k}, 0, 1\right).$$

# %%
import math

import matplotlib.pyplot as plt
import numpy as np
from _figures import chart, finish, grid
from _runtime import start

import softrice as sr
from softrice.obscurance import default_radius, pixel_radius
from softrice.obscurance import line_sampling as ls
from softrice.obscurance.bilateral import bilateral_blur
from softrice.reference.obscurance import exhaustive_obscurance

L = start("13_line_sampling", width=480, height=270)
scene = sr.builtin_scene("sushi-bar")
depth = sr.render(scene, L.width, L.height, shadow_filter=None).gbuffer.view_depth
fov, R, seed = scene.camera.fov_y, default_radius(depth), L.seed
exact = exhaustive_obscurance(depth, R, fov)

# %% [markdown]
# ## Step 1 — One pixel, by hand
#
# The slide's loop for one pixel in a crease (obscurance about 0.7): `disk_samples` gives
# the area-uniform points ($r = \sqrt{u_1}$, $a = 2\pi u_2$), turned by the pixel's own
# angle; we read the depth under each, weight by $v_k$, and compare with `line_sampling`.

# %%
n = 16
r_px = pixel_radius(depth, R, fov)
rows, cols = np.indices(depth.shape)
room = np.minimum(np.minimum(rows, L.height - 1 - rows), np.minimum(cols, L.width - 1 - cols))
ok = np.isfinite(exact) & (r_px > 4) & (r_px < room)  # a disk a few pixels wide, on screen
i, j = np.unravel_index(np.argmin(np.where(ok, np.abs(exact - 0.7), 9)), depth.shape)
p = ls.disk_samples(n, seed * ls.PATTERNS + ls.pattern_index(seed, i, j))
t = ls.rotation_angle(seed, i, j)
q = p @ np.array([[math.cos(t), math.sin(t)], [-math.sin(t), math.cos(t)]])
xy = np.array([j + 0.5, i + 0.5]) + r_px[i, j] * q
z = depth[np.floor(xy[:, 1]).astype(int), np.floor(xy[:, 0]).astype(int)]
v = np.sqrt(1 - np.sum(p * p, axis=1)) * R
f = np.where(np.isnan(z), 0.0, np.clip((depth[i, j] + v - z) / (2 * v), 0, 1))
by_hand = float(np.sum(v * f) / np.sum(v))
library = float(ls.line_sampling(depth, R, fov, samples=n, seed=seed)[i, j])
L.say(f"pixel ({i}, {j}): R = {R:.3f} m, disk {r_px[i, j]:.1f} px; O by hand {by_hand:.6f}, "
      f"line_sampling {library:.6f}, exact {exact[i, j]:.4f}")  # fmt: skip
fig, ax = plt.subplots(figsize=(4.8, 3.6), dpi=100)
half = int(r_px[i, j]) + 3
rows, cols = slice(max(0, i - half), i + half + 1), slice(max(0, j - half), j + half + 1)
ax.imshow(depth[rows, cols], cmap="gray_r", extent=(cols.start, cols.stop, rows.stop, rows.start))
ax.add_patch(plt.Circle((j + 0.5, i + 0.5), r_px[i, j], fill=False, color="tab:cyan"))
dots = ax.scatter(xy[:, 0], xy[:, 1], c=f, cmap="inferno", vmin=0, vmax=1, edgecolors="w")
fig.colorbar(dots, ax=ax, label="occupied part f_k of the chord")
L.show(finish(fig, "the disk of one pixel on the depth buffer"), "one_pixel")

# %% [markdown]
# ## Step 2 — 1, 10, 100 and 1000 samples (the slides)
#
# More lines per pixel, less noise; the last panel is the integral line sampling converges
# to (`reference.exhaustive_obscurance`: every point of the disk).

# %%
counts = (1, 10, 100, 1000)
estimates = {k: ls.line_sampling(depth, R, fov, samples=k, seed=seed) for k in counts}
shown = {f"{k} sample(s)": o for k, o in estimates.items()} | {"exact": exact}
L.show(grid(shown, columns=3, cmap="magma", vmin=0, vmax=1, colorbar="obscurance"), "counts",
       key=True)  # fmt: skip

# %% [markdown]
# ## Step 3 — Convergence
#
# Each sample is an independent estimate, so the error falls as $1/\sqrt{N}$: ten times
# the samples for a third of the noise, which is why lesson 14 looks for one lookup instead.

# %%
counts = (1, 3, 10, 30, 100, 300, 1000)
rmse = [float(np.sqrt(np.nanmean((ls.line_sampling(depth, R, fov, samples=k, seed=seed)
                                  - exact) ** 2))) for k in counts]  # fmt: skip
for k, e in zip(counts, rmse, strict=True):
    L.say(f"{k:5d} samples: RMSE {e:.4f}")
series = {"line sampling": rmse, "1/sqrt(N)": [rmse[0] / math.sqrt(k) for k in counts]}
L.show(chart(counts, series, "samples per pixel N", "RMSE against exact", logx=True, logy=True),
       "convergence")  # fmt: skip

# %% [markdown]
# ## Step 4 — Blur the noise, but not across silhouettes
#
# Real-time renderers take few samples and blur the noise away. A plain Gaussian also
# carries the dark rim of a crease across a silhouette onto the open floor behind it. A
# bilateral filter (Tomasi & Manduchi, ICCV 1998) with the depth buffer as its guide weights
# each neighbour by its screen distance *and* its depth, $\exp(-(z_q - z_p)^2 / 2(\tau
# z_p)^2)$ with $\tau = 0.02$: across a 20 % depth step that is $e^{-50}$
# (`obscurance.bilateral.bilateral_blur`, `render(..., obscurance_blur=2.0)`). The titles
# are each image's RMSE against the exact integral: the bilateral blur cuts 16 samples'
# error by 3.5 times (0.107 to 0.031 at 480 x 270; 1000 samples: 0.012), the plain one by
# less, because it smears the dark rims of the stools and the counter onto the floor.

# %%
noisy = ls.line_sampling(depth, R, fov, samples=16, seed=seed)
blurred = {"16 samples": noisy,
           "bilateral, 2 px": bilateral_blur(noisy, depth, sigma=2.0, depth_tolerance=0.02),
           "plain Gaussian, 2 px": bilateral_blur(noisy, depth, sigma=2.0, depth_tolerance=1e3),
           "1000 samples": estimates[1000]}  # fmt: skip
blur_rmse = {k: float(np.sqrt(np.nanmean((o - exact) ** 2))) for k, o in blurred.items()}
for k, e in blur_rmse.items():
    L.say(f"{k:22s} RMSE {e:.4f}")
shown = {f"{k}: RMSE {e:.3f}": blurred[k] for k, e in blur_rmse.items()}
L.show(grid(shown | {"exact": exact}, columns=3, cmap="magma", vmin=0, vmax=1), "bilateral")
