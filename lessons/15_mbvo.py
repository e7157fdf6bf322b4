# %% [markdown]
# # Lesson 15 — Moment-based volumetric obscurance (MBVO)
#
# Area sampling (lesson 14) models the depths under a footprint by two moments, so a
# footprint that holds a near rim and a far floor looks like one blurred surface in
# between. MBVO borrows moment shadow mapping (lesson 10): four moments $b_j = E[u^j]$ of
# the normalised depths $u$ under the footprint, and their canonical three-point
# representation $(z_i, w_i)$ as the footprint's depth distribution, so
#
# $$O = \text{coverage} \cdot \sum_{i=1}^{3} w_i\, f(z_i), \qquad
#   f(z) = \mathrm{clamp}\!\left(\frac{d + R - z}{2R}, 0, 1\right),$$
#
# $f$ the occupied part of the chord behind a surface at $z$
# ([docs/techniques.md](../docs/techniques.md)).

# %%
import matplotlib.pyplot as plt
import numpy as np
from _figures import finish, grid
from _runtime import start

import softrice as sr
from softrice.obscurance import area_sampling, default_radius, mbvo, pixel_radius
from softrice.reference.obscurance import exhaustive_obscurance
from softrice.views import display_image

L = start("15_mbvo", width=480, height=270)
scene = sr.builtin_scene("sushi-bar")
depth = sr.render(scene, L.width, L.height, shadow_filter=None).gbuffer.view_depth
fov, R = scene.camera.fov_y, default_radius(depth)
t = mbvo.mbvo_terms(depth, R, fov)

# %% [markdown]
# ## Step 1 — Four moments of every footprint
#
# Box means of $(c, cu, cu^2, cu^3, cu^4)$ over each pixel's footprint (summed-area tables,
# as in lesson 14), divided by the covered fraction $c$; $u$ maps the frame's depth range
# into $[0, 1]$.

# %%
shown = {f"b{k + 1} = E[u^{k + 1}]": t["b"][..., k] for k in range(4)}
L.show(grid(shown, columns=4, cmap="viridis"), "moments")

# %% [markdown]
# ## Step 2 — One pixel: three depths rebuilt from four moments
#
# For a pixel on a depth edge, the true depths under its footprint (histogram) against the
# three support depths and weights the moments give (pinned at the pixel's own depth). The
# obscurance by hand is the weighted occupancy of those three depths.

# %%
with np.errstate(invalid="ignore"):
    spread = np.ptp(t["z"], axis=-1) / R  # how far apart the three depths lie
ok = np.isfinite(spread) & (t["coverage"] > 0.99) & (t["w"].min(axis=-1) > 0.1) & (spread < 8)
i, j = np.unravel_index(np.argmax(np.where(ok, spread, -1)), depth.shape)
d, z, w = depth[i, j], t["z"][i, j], t["w"][i, j]
by_hand = float(t["coverage"][i, j] * np.sum(w * np.clip((d + R - z) / (2 * R), 0, 1)))
library = float(mbvo.mbvo(depth, R, fov)[i, j])
L.say(f"pixel ({i}, {j}): d = {d:.3f} m, support {np.round(z, 3)} m, weights {np.round(w, 3)};"
      f" O by hand {by_hand:.5f}, mbvo {library:.5f}")  # fmt: skip
half = max(1, int(round(area_sampling.SAT_HALF_WIDTH * pixel_radius(depth, R, fov)[i, j])))
under = depth[max(0, i - half) : i + half + 1, max(0, j - half) : j + half + 1]
fig, ax = plt.subplots(figsize=(6.4, 3.2), dpi=100)
ax.hist(under[np.isfinite(under)], bins=40, weights=np.full(np.isfinite(under).sum(),
        1 / np.isfinite(under).sum()), color="0.7", label="true depths (share)")  # fmt: skip
ax.stem(z, w, linefmt="C1-", markerfmt="C1s", basefmt=" ", label="three points from b")
ax.axvspan(d - R, d + R, color="C0", alpha=0.15, label="the chord [d - R, d + R]")
ax.set_xlabel("view depth (m)")
ax.legend(fontsize=8)
L.show(finish(fig, f"pixel ({i}, {j}): O = {library:.3f}"), "one_pixel")

# %% [markdown]
# ## Step 3 — MBVO on and off
#
# Against the exact integral and area sampling, and the scene rendered without and with
# it (`render(obscurance="mbvo")`). Its error and the light it takes are small, so those
# two panels are enlarged ten times: 0.1 is the colour bar's top.

# %%
exact = exhaustive_obscurance(depth, R, fov)
ours = mbvo.mbvo(depth, R, fov)
area = area_sampling.area_sampling(depth, R, fov)
for name, o in {"MBVO": ours, "area sampling": area}.items():
    L.say(f"{name:14s} RMSE against exact: {np.sqrt(np.nanmean((o - exact) ** 2)):.4f}")
off = sr.render(scene, L.width, L.height, obscurance=None)
on = sr.render(scene, L.width, L.height, obscurance="mbvo")
pictures = {"MBVO off": display_image(off), "MBVO on": display_image(on)}
off_luma, on_luma = (pictures[k] @ [0.2126, 0.7152, 0.0722] for k in pictures)
taken = np.where(on.gbuffer.mask, off_luma - on_luma, np.nan)
shown = {"MBVO": ours, "exact": exact, "|MBVO - exact| × 10": 10 * np.abs(ours - exact)}
shown |= pictures | {"display luma taken by MBVO × 10": 10 * taken}
bar = "obscurance O (the × 10 panels: 0.1 at the top)"
L.show(grid(shown, columns=3, cmap="magma", vmin=0, vmax=1, colorbar=bar), "on_off", key=True)
