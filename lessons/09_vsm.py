# %% [markdown]
# # Lesson 09 — Variance shadow maps and the Chebyshev bound
#
# Averaging depths is meaningless, so a hard shadow map cannot be blurred, mipmapped or
# multisampled. A variance shadow map (Donnelly & Lauritzen, *Variance shadow maps*, I3D
# 2006) stores the moments $(z, z^2)$ instead: they *can* be filtered, and from the filtered
# mean $\mu$ and variance $\sigma^2$ Chebyshev's inequality bounds the visibility. The scene:
# a table top over the ground and a small slab high above it, a vertical sun, the camera
# under the table.

# %%
import matplotlib.pyplot as plt
import numpy as np
from _figures import chart, finish, grid
from _runtime import start
from _shared import footprint, overlapping_casters

import softrice as sr
from softrice import reference
from softrice.shadows import evsm, filtering, vsm
from softrice.views import display_image

L = start("09_vsm", width=640, height=360)
scene, blur = overlapping_casters(), 2.0
size = 64 if L.small else 256
frame = sr.render(scene, L.width, L.height, cascades=1, shadow_size=size, shadow_filter="vsm",
                  shadow_blur=blur)  # fmt: skip
c = frame.shadows.cascades[0]

# %% [markdown]
# ## Step 1 — Moments, and their blur
#
# Black is the high slab (depth near 0), grey the table top, white the ground (the colour
# bar: 0 at the map's near plane, 1 at its far plane; the variance is shown 4x). Blurred, a
# texel holds the mean and mean square of the depths under its footprint: the first two
# moments of a depth *distribution*. $b_2 - b_1^2$, its variance, is zero where one surface
# is seen and large only where two depths mix.

# %%
b = vsm.moments(c.depth)
blurred = filtering.gaussian_blur(b, blur)
variance = blurred[..., 1] - blurred[..., 0] ** 2
L.say(f"our blur = the renderer's moment map: {np.array_equal(blurred, c.moments)}")
shown = {"z": b[..., 0], "z²": b[..., 1], "blurred z": blurred[..., 0],
         "variance × 4": 4 * variance}  # fmt: skip
L.show(grid(shown, cmap="gray", vmin=0, vmax=1, colorbar="moment (depth from the sun)"), "moments")

# %% [markdown]
# ## Step 2 — The Chebyshev bound for one texel
#
# For a fragment at depth $z_f > \mu$:
#
# $$P(z \ge z_f) \le p_{max}(z_f) = \frac{\sigma^2}{\sigma^2 + (z_f - \mu)^2}.$$
#
# We pick a texel whose footprint mixes a quarter slab with three quarters table, and
# draw the true visibility of its depth distribution against $p_{max}$. Behind *both*
# occluders (the ground, $z_f \approx 1$) the truth is 0 but the bound is not: light leaks.

# %%
mu, mean_sq = blurred[..., 0].astype(np.float64), blurred[..., 1].astype(np.float64)
mix = (mu > 0.02) & (mu < 0.68) & (mean_sq < 0.49)  # slab and table only, no ground
i, j = np.unravel_index(np.argmin(np.where(mix, np.abs(mu - 0.75 * 0.695), np.inf)), mu.shape)
depths, weights = footprint(c.depth, i, j, blur)
z_f = np.linspace(0.0, 1.0, 401)
truth_curve = 1 - (weights[None] * (depths[None] < z_f[:, None])).sum(1)
m1, var = mu[i, j], max(mean_sq[i, j] - mu[i, j] ** 2, 1e-5)
by_hand = np.where(z_f <= m1, 1.0, var / (var + (z_f - m1) ** 2))
library = vsm.chebyshev(np.broadcast_to(blurred[i, j].astype(np.float64), (len(z_f), 2)), z_f)
L.say(f"texel ({i}, {j}): mu = {m1:.3f}, sigma² = {var:.4f}; p_max at z_f = 1: "
      f"by hand {by_hand[-1]:.4f}, vsm.chebyshev {library[-1]:.4f}")  # fmt: skip
series = {"true P(z >= z_f)": truth_curve, "Chebyshev p_max": library}
L.show(chart(z_f, series, "fragment depth z_f", "visibility", marker=None), "chebyshev")

# %% [markdown]
# ## Step 3 — Light bleeding in the frame
#
# The rendered frame against ray-traced truth: the ground under the table's shadow should
# be black, but where the slab's shadow falls on the table's, the blurred texels mix two
# occluders and the bound lets light through. We count only the ground where the two
# occluders overlap: under the slab (1.2 m square), widened by the blur's reach (3 sigma, in
# the map's texels); the table's own shadow edge is the blur's penumbra, not a leak. The
# leaking pixels there (truly shadowed, more than 2 % lit) are in red.

# %%
truth = reference.ray_traced_visibility(scene, frame.gbuffer)
texel_m = (c.hi[0] - c.lo[0]) / c.size  # metres per shadow-map texel
reach = 0.6 + 3 * blur * texel_m  # the slab's half width + the blur's reach
x, y, z = np.moveaxis(frame.gbuffer.position, -1, 0)
deep = (truth == 0) & (y < 0.3) & (np.abs(x) < reach) & (np.abs(z) < reach)
leak = reference.light_leak(frame.visibility, truth, threshold=0.02, mask=deep)
L.say(f"{100 * leak:.1f} % of the ground pixels where the occluders overlap get more than 2 % "
      f"light ({deep.sum()} pixels)")  # fmt: skip
picture = display_image(frame)
picture[deep & (frame.visibility > 0.02)] = (1.0, 0.1, 0.1)
shown = {"ray-traced truth": truth, "VSM visibility": frame.visibility, "leak (red)": picture}
bar = "visibility (0 shadowed, 1 lit)"
L.show(grid(shown, cmap="gray", vmin=0, vmax=1, colorbar=bar), "bleeding", key=True)

# %% [markdown]
# ## Step 4 — Light-bleeding reduction
#
# Lauritzen's fix maps visibilities below `amount` to 0 and rescales the rest:
# $\mathrm{clamp}((p - a)/(1 - a), 0, 1)$ (`vsm.reduce_light_bleeding`, `vsm_bleeding=`).
# It removes the leak at the price of darker, harder penumbrae.

# %%
shown = {}
for amount in (0.0, 0.2, 0.4):
    f = sr.render(scene, L.width, L.height, cascades=1, shadow_size=size, shadow_filter="vsm",
                  shadow_blur=blur, vsm_bleeding=amount)  # fmt: skip
    leak_a = reference.light_leak(f.visibility, truth, threshold=0.02, mask=deep)
    shown[f"amount {amount:g}: {100 * leak_a:.1f} % leak"] = f.visibility
L.show(grid(shown, cmap="gray", vmin=0, vmax=1, colorbar="visibility"), "reduction")

# %% [markdown]
# ## Step 5 — A warp instead of a threshold: EVSM
#
# Exponential variance shadow maps (Lauritzen & McCool, *Layered variance shadow maps*, GI
# 2008) bound the moments of $e^{c z}$ instead of $z$: the warp stretches the gap between
# the occluder and a receiver just behind it, so Chebyshev's bound tightens there. Two
# texels: half at depth 0.3 and half at 0.6, a receiver at 0.62 (the classic leak: VSM lets
# 44 % of the light through, EVSM2 1.2 %); and 99 % at 0.2 with 1 % of far ground at 0.8,
# a receiver at 0.6: the positive warp's mean is dominated by the far 1 % and EVSM2 lights
# it fully, the negative warp $-e^{-c' z}$ of EVSM4 keeps it dark (0.010).
# The chart: the visibility each bound gives at every receiver depth $z_f$.

# %%
texels = {"half 0.3, half 0.6": ([0.3, 0.6], [0.5, 0.5]), "99 % 0.2, 1 % 0.8": ([0.2, 0.8],
          [0.99, 0.01])}  # fmt: skip


def bounds(b2, b4, t):
    """VSM's, EVSM2's and EVSM4's visibility at receiver depths ``t`` (no variance floor)."""
    return {"VSM": vsm.chebyshev(b2, t, 0.0),
            "EVSM2": evsm.evsm_visibility(b4[:2], t, min_variance=0.0),
            "EVSM4": evsm.evsm_visibility(b4, t, min_variance=0.0)}  # fmt: skip


z_f, at_receiver = np.linspace(0.0, 1.0, 401), {}
fig, axes = plt.subplots(1, 2, figsize=(8.4, 3.2), dpi=100, sharey=True)
for ax, (name, (z, w)), at in zip(axes, texels.items(), (0.62, 0.6), strict=True):
    z, w = np.array(z), np.array(w)
    b2, b4 = w @ vsm.moments(z, np.float64), w @ evsm.moments(z, dtype=np.float64)
    at_receiver[name] = {k: float(v) for k, v in bounds(b2, b4, at).items()}
    L.say(f"{name}, receiver at {at}: "
          + ", ".join(f"{k} {v:.3f}" for k, v in at_receiver[name].items()))  # fmt: skip
    for k, v in bounds(b2, b4, z_f).items():
        ax.plot(z_f, v, label=k)
    ax.axvline(at, color="0.5", linestyle=":", label=f"receiver {at}")
    ax.set(title=f"texel: {name}", xlabel="receiver depth z_f", ylabel="visibility bound")
    ax.legend(fontsize=8)
L.show(finish(fig), "evsm")
