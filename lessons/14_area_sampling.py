# %% [markdown]
# # Lesson 14 — Area sampling: one lookup per pixel
#
# Line sampling (lesson 13) reads many depths per pixel. Area sampling (Loos & Sloan 2010)
# reads one *statistical description* of the depths under the sphere's screen footprint,
# as variance shadow maps do (lesson 09): box means of $z$ and $z^2$ give their mean $\mu$
# and standard deviation $\sigma$, read in constant time from summed-area tables (or the
# seed's mipmaps, `footprint="mip"`). The depths are then taken as uniform on
# $[\mu - h, \mu + h]$, and the seed's term integrates the resulting occupancy ramp over the
# sphere's central chord $[d - R, d + R]$:
#
# $$V_c(z_0, z_1, a, b) = \frac{a}{2}(z_1^2 - z_0^2) + b\,(z_1 - z_0).$$

# %%
import numpy as np
from _figures import chart, grid
from _runtime import start

import softrice as sr
from softrice.obscurance import area_sampling as asm
from softrice.obscurance import default_radius
from softrice.obscurance.line_sampling import line_sampling
from softrice.reference.obscurance import exhaustive_obscurance
from softrice.views import display_image

L = start("14_area_sampling", width=480, height=270)
scene = sr.builtin_scene("sushi-bar")
depth = sr.render(scene, L.width, L.height, shadow_filter=None).gbuffer.view_depth
fov, R = scene.camera.fov_y, default_radius(depth)

# %% [markdown]
# ## Step 1 — Mean and standard deviation of the footprint
#
# `footprint_stats` averages $(c, c z, c z^2)$ ($c$ = covered) over a square of half-width
# $0.775\,r_{px}$ around each pixel, the square whose spread matches the chord-weighted disk:
# $\mu = E z$, $\sigma^2 = E z^2 - \mu^2$. $\sigma$ is large on silhouettes and creases,
# zero on a flat camera-facing footprint.

# %%
st = asm.footprint_stats(depth, R, fov)
with np.errstate(invalid="ignore"):
    rel = st.sigma / R
shown = {"view depth d (log)": np.log(depth), "mean mu (log)": np.log(st.mu),
         "std sigma / R": np.minimum(rel, 2.0)}  # fmt: skip
bars = {"view depth d (log)": "ln d (d in m)", "mean mu (log)": "ln mu (mu in m)",
        "std sigma / R": "sigma / R (cut at 2)"}  # fmt: skip
L.show(grid(shown, cmap="viridis", colorbar=bars), "mean_and_sigma", key=True)

# %% [markdown]
# ## Step 2 — The $V_c$ term for one pixel
#
# The occupancy ramp $P(Z < z) = a z + b$ with $a = 1/(2h)$, $b = (h - \mu)/(2h)$ is
# clamped to 0 in front of $\mu - h$ and to 1 behind $\mu + h$. Split the chord where it
# saturates, integrate each piece with $V_c$ (the saturated ones count fully), divide by
# $2R$: the occupied fraction. The seed writes $h = \sigma$; a uniform distribution of
# standard deviation $\sigma$ has $h = \sqrt{3}\,\sigma$, softrice's default (`SPREAD`).

# %%
ok = np.isfinite(st.sigma) & (st.sigma > 0.3 * R) & (st.coverage > 0.99)
i, j = np.argwhere(ok)[np.count_nonzero(ok) // 2]
d, mu, h = float(depth[i, j]), float(st.mu[i, j]), asm.SPREAD * float(st.sigma[i, j])
a, b = 1 / (2 * h), (h - mu) / (2 * h)


def V_c(z0, z1):
    return a * (z1**2 - z0**2) / 2 + b * (z1 - z0)


z_a, z_b = d - R, d + R
lo, hi = np.clip([mu - h, mu + h], z_a, z_b)
by_hand = (V_c(lo, hi) + (z_b - hi)) / (2 * R)  # the ramp's piece, and the part behind it
library = float(asm.area_sampling(depth, R, fov)[i, j])
L.say(f"pixel ({i}, {j}): d = {d:.3f}, mu = {mu:.3f}, h = {h:.3f} m; O by hand {by_hand:.6f},"
      f" area_sampling {library:.6f}")  # fmt: skip
z = np.linspace(z_a, z_b, 200)
ramp = np.clip(a * z + b, 0, 1)
title = f"O = area under the ramp / 2R = {library:.3f}"
fig = chart(z, {"occupancy P(Z < z)": ramp}, "depth along the chord (m)", "occupied",
            marker=None, title=title)  # fmt: skip
fig.axes[0].fill_between(z, ramp, alpha=0.3)
L.show(fig, "v_c")

# %% [markdown]
# ## Step 3 — Against line sampling and the exact integral
#
# One lookup against 100 lines per pixel and the exact integral; then the scene with and
# without obscurance (`render(obscurance="as")`, which darkens the sky term).

# %%
exact = exhaustive_obscurance(depth, R, fov)
area = asm.area_sampling(depth, R, fov)
lines = line_sampling(depth, R, fov, samples=100)
for name, o in {"area sampling": area, "line sampling, 100": lines}.items():
    L.say(f"{name:18s} RMSE against exact: {np.sqrt(np.nanmean((o - exact) ** 2)):.4f}")
off = sr.render(scene, L.width, L.height, shadow_filter="pcf", obscurance=None)
on = sr.render(scene, L.width, L.height, shadow_filter="pcf", obscurance="as")
shown = {"area sampling": area, "line sampling, 100 samples": lines, "exact": exact}
shown |= {"without obscurance": display_image(off), "with area sampling": display_image(on)}
L.show(grid(shown, columns=3, cmap="magma", vmin=0, vmax=1), "against_exact")
