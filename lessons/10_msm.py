# %% [markdown]
# # Lesson 10 — Moment shadow mapping: four moments and the Hamburger bound
#
# Two moments cannot tell a texel that mixes two occluders from one that lies half in front
# of the receiver (lesson 09's leak). Moment shadow mapping (Peters & Klein, *Moment shadow
# mapping*, I3D 2015; seed slides, part 4) stores $b = (z, z^2, z^3, z^4)$ and, from the
# filtered moments, computes the *sharpest* lower bound on the shadow intensity they allow:
# the Hamburger 4MSM, three small solves per fragment. The scene is lesson 09's.

# %%
import matplotlib.pyplot as plt
import numpy as np
from _figures import finish, grid
from _runtime import start
from _shared import footprint, overlapping_casters

import softrice as sr
from softrice import reference
from softrice.shadows import msm

L = start("10_msm", width=640, height=360)
scene, blur, alpha = overlapping_casters(), 2.0, 3e-5
size = 64 if L.small else 256
frame = sr.render(scene, L.width, L.height, cascades=1, shadow_size=size, shadow_filter="msm",
                  shadow_blur=blur, msm_alpha=alpha)  # fmt: skip
c = frame.shadows.cascades[0]
depth = c.depth if c.depth.ndim == 2 else c.depth[0]

# %% [markdown]
# ## Step 1 — Four filtered moments
#
# The map's $b_k = E[z^k]$ after the Gaussian blur; the red dot is the texel of step 2,
# on the edge of the slab's shadow over the table (a quarter slab, three quarters table).

# %%
b = c.moments.astype(np.float64)
mix = (b[..., 0] > 0.02) & (b[..., 0] < 0.68) & (b[..., 1] < 0.49)  # slab and table only
i, j = np.unravel_index(np.argmin(np.where(mix, np.abs(b[..., 0] - 0.52), np.inf)), mix.shape)
fig, axes = plt.subplots(1, 4, figsize=(10.0, 2.8), dpi=100)
for k, ax in enumerate(axes):
    ax.imshow(b[..., k], cmap="gray", vmin=0, vmax=1)
    ax.plot(j, i, "o", color="red", markersize=4)
    ax.set_title(f"b{k + 1} = E[z^{k + 1}]", fontsize=9)
    ax.set_axis_off()
L.show(finish(fig), "moments")

# %% [markdown]
# ## Step 2 — The three solves, by hand, for one texel
#
# With the biased moments $b' = (1 - \alpha) b + \alpha (0.5, 0.5, 0.5, 0.5)$:
#
# 1. solve $B\,c = (1, z_f, z_f^2)$ with the Hankel matrix
#    $B = \begin{pmatrix}1 & b_1 & b_2\\ b_1 & b_2 & b_3\\ b_2 & b_3 & b_4\end{pmatrix}$;
# 2. the roots $z_2, z_3$ of $c_3 z^2 + c_2 z + c_1 = 0$;
# 3. solve $V w = (1, b_1, b_2)$ with
#    $V = \begin{pmatrix}1 & 1 & 1\\ z_f & z_2 & z_3\\ z_f^2 & z_2^2 & z_3^2\end{pmatrix}$
#    (the slide prints the right-hand side with two rows; it has three);
# 4. the shadow intensity is the sum of the $w_i$ with $z_i < z_f$.
#
# The points $z_f, z_2, z_3$ with weights $w$ are a distribution with the texel's four
# moments; it is the one that puts as little mass in front of $z_f$ as those moments allow.
# This footprint holds only two depths, so the three points find them exactly.

# %%
z_f = 0.98  # a receiver on the ground, behind both occluders
b1, b2, b3, b4 = msm.bias_moments(b[i, j], alpha, dtype=np.float64)
coefficients = np.linalg.solve([[1, b1, b2], [b1, b2, b3], [b2, b3, b4]], [1, z_f, z_f**2])
z2, z3 = np.sort(np.roots(coefficients[::-1]).real)
support = np.array([z_f, z2, z3])
w = np.linalg.solve(np.vander(support, 3, increasing=True).T, [1, b1, b2])
by_hand = float(w[1:][support[1:] < z_f].sum())
library = float(msm.hamburger(b[i, j], z_f, alpha, dtype=np.float64))
depths, weights = footprint(depth, i, j, blur)
L.say(f"texel ({i}, {j}): support {np.round(support, 4)}, weights {np.round(w, 4)}")
L.say(f"shadow intensity by hand {by_hand:.6f}, msm.hamburger {library:.6f}, "
      f"true {weights[depths < z_f].sum():.6f}")  # fmt: skip
fig, ax = plt.subplots(figsize=(6.4, 3.2), dpi=100)
ax.stem(depths, weights, linefmt="C0-", markerfmt="C0o", basefmt=" ", label="true footprint")
ax.stem(support, w, linefmt="C1--", markerfmt="C1s", basefmt=" ", label="canonical 3 points")
ax.axvline(z_f, color="0.4", linestyle=":", label="z_f")
ax.set_xlabel("depth")
ax.set_ylabel("weight")
ax.legend(fontsize=8)
L.show(finish(fig, f"texel ({i}, {j}): shadow intensity {library:.3f}"), "support", key=True)

# %% [markdown]
# ## Step 3 — A whole map, and MSM against VSM
#
# `msm.hamburger` runs the same solves on every fragment (Numba; `method="numpy"` is the
# vectorised reading). In the frame, where VSM leaks a ring of light under the two
# occluders, MSM's bound stays dark; the leak is measured against ray-traced truth as in
# lesson 09 (what remains for both is the blur's soft front edge, nearest the camera).

# %%
truth = reference.ray_traced_visibility(scene, frame.gbuffer)
deep = (truth == 0) & ~reference.shadow_edge_mask(truth, max(3, L.width // 40))
shown = {"ray-traced truth": truth}
for technique in ("vsm", "msm"):
    f = sr.render(scene, L.width, L.height, cascades=1, shadow_size=size,
                  shadow_filter=technique, shadow_blur=blur, msm_alpha=alpha)  # fmt: skip
    leak = reference.light_leak(f.visibility, truth, threshold=0.02, mask=deep)
    L.say(f"{technique}: {100 * leak:.1f} % of deep-shadow pixels get more than 2 % light")
    shown[f"{technique.upper()}: {100 * leak:.1f} % leak"] = f.visibility
L.show(grid(shown, cmap="gray", vmin=0, vmax=1), "vsm_vs_msm")

# %% [markdown]
# ## Step 4 — Every filterable map on the sushi bar
#
# The same frame (SDSM, 2 cascades of 512², blur 1 texel) with each moment map: VSM
# (lesson 09), EVSM2/EVSM4 (lesson 09's last step), MSM, MSM with the light-bleeding
# reduction (`msm_bleeding=0.2`: lesson 09's rescale on MSM's visibility, as Peters & Klein
# suggest), and MSM with the Hausdorff bound (`msm_bound="hausdorff"`: the
# moments of a distribution on [0, 1], not on the whole line; it differs where the support
# leaves [0, 1]). Each title is the share of truly shadowed pixels (2 px or more from a
# true edge) that the map lights. At 640 x 360: VSM 10.2 %, EVSM2 14.6 % (its blurred
# leak, benchmarks/RESULTS.md), EVSM4 8.8 %, MSM 6.7 %, MSM with the reduction 4.1 % (and
# darker penumbrae), Hausdorff 6.5 %: four moments leak least.

# %%
bar = sr.builtin_scene("sushi-bar")
kw = dict(partition="sdsm", cascades=2, shadow_size=128 if L.small else 512, shadow_blur=1.0)
maps = {"vsm": {}, "evsm2": {}, "evsm4": {}, "msm": {},
        "msm, bleeding 0.2": {"msm_bleeding": 0.2},
        "msm, hausdorff": {"msm_bound": "hausdorff"}}  # fmt: skip
bar_truth, leaks, by_map = None, {}, {}
for name, extra in maps.items():
    f = sr.render(bar, L.width, L.height, shadow_filter=name.split(",")[0], **kw, **extra)
    if bar_truth is None:
        bar_truth = reference.ray_traced_visibility(bar, f.gbuffer)
        facing = reference.lit_facing_mask(f.gbuffer, bar.light)
    leaks[name] = reference.light_leak(f.visibility, bar_truth, edge_radius=2, mask=facing)
    L.say(f"{name:18s} lights {100 * leaks[name]:.2f} % of the truly shadowed pixels")
    by_map[f"{name}: {100 * leaks[name]:.1f} % leak"] = f.visibility
L.show(grid(by_map, columns=3, cmap="gray", vmin=0, vmax=1, colorbar="visibility"),
       "filters")  # fmt: skip
