# %% [markdown]
# # Lesson 11 — Filtering moment shadow maps: MSAA and blur
#
# A depth map can only be compared, so its shadow edges are stair-stepped (hard) or
# softened afterwards by averaging many comparisons (PCF). A moment map (lesson 10) can be
# filtered *before* the lookup: the MSAA resolve averages the moments of each texel's
# samples, a Gaussian blur averages over neighbouring texels (Peters & Klein 2015, sec. 5).
# Here on one enlarged shadow edge; the cost of each filter is in
# [benchmarks/RESULTS.md](../benchmarks/RESULTS.md).

# %%
import numpy as np
from _figures import crop, grid
from _runtime import start

import softrice as sr
from softrice import reference
from softrice.shadows import msm

L = start("11_msm_filtering", width=640, height=360)
scene = sr.builtin_scene("box-on-plane")
size = 64 if L.small else 128  # a coarse map, so the texels show


def render(technique, msaa=1, sigma=0.0):
    return sr.render(scene, L.width, L.height, cascades=1, shadow_size=size,
                     shadow_filter=technique, shadow_msaa=msaa, shadow_blur=sigma)  # fmt: skip


hard = render("hard")
truth = reference.ray_traced_visibility(scene, hard.gbuffer)
ground = hard.gbuffer.normal[..., 1] > 0.9
edge = np.argwhere(reference.shadow_edge_mask(truth, 1) & ground)  # the shadow's edge on the ground
centre = tuple(edge[len(edge) // 3])
window = (max(12, L.height // 5), max(20, L.width // 5))


def zoom(visibility):
    return crop(visibility, centre, window)


# %% [markdown]
# ## Step 1 — An edge: compared, or filtered after
#
# The ray-traced truth has a sharp edge. The hard comparison puts it on the texel grid
# (stairs); PCF averages comparisons, which blurs the stairs but keeps them; MSM with no
# filtering is as hard as the hard lookup.

# %%
shown = {"truth": zoom(truth), "hard": zoom(hard.visibility)}
shown |= {"PCF": zoom(render("pcf").visibility), "MSM, unfiltered": zoom(render("msm").visibility)}
L.show(grid(shown, cmap="gray", vmin=0, vmax=1, colorbar="visibility"), "edge")

# %% [markdown]
# ## Step 2 — MSAA: the resolve averages moments
#
# With `shadow_msaa=S` the map is rasterized with S samples per texel (lesson 01's sample
# positions) and the moment map is the *mean of the samples' moments*: a texel half covered
# by the caster holds the moments of a two-depth distribution, so its lookup returns a
# fractional shadow, an anti-aliased edge.

# %%
shown = {}
for samples in (1, 4, 8):
    f = render("msm", msaa=samples)
    shown[f"MSM, {samples} sample(s) per texel"] = zoom(f.visibility)
c = f.shadows.cascades[0]
by_hand = msm.moments(c.depth.astype(np.float64)).mean(axis=0)  # (S, H, W) samples
L.say(f"max |mean of the 8 samples' moments - the frame's moment map| = "
      f"{np.abs(by_hand - c.moments).max():.1e}")  # fmt: skip
L.show(grid(shown, cmap="gray", vmin=0, vmax=1, colorbar="visibility"), "msaa", key=True)

# %% [markdown]
# ## Step 3 — Gaussian blur: softness against light leaking
#
# A blur of $\sigma$ texels widens the penumbra, and mixes more depths into each texel:
# where several occluders mix, even MSM's bound lets some light through. The titles give
# each blur's share of soft pixels in the crop ($0.02 < v < 0.98$) and its light leak
# (truly shadowed pixels, 2 px or more from an edge, that it lights at $v \ge 0.5$).

# %%
shown = {}
for sigma in (0.0, 1.0, 2.0, 4.0):
    f = render("msm", msaa=4, sigma=sigma)
    v = zoom(f.visibility)
    soft = np.mean((v > 0.02) & (v < 0.98))
    leak = reference.light_leak(f.visibility, truth, edge_radius=2)
    name = f"sigma {sigma:g}: {100 * soft:.0f} % soft, {100 * leak:.2f} % leak"
    shown[name] = v
L.show(grid(shown, columns=2, cmap="gray", vmin=0, vmax=1, colorbar="visibility"), "blur")

# %% [markdown]
# ## Step 4 — Blending cascades: the seam
#
# Where one cascade hands over to the next, the texel size jumps, and with it the width of
# a filtered penumbra: a visible seam. Filterable maps make the cure cheap (Lauritzen,
# Salvi & Lefohn 2011 blend the cascades of SDSM): in the last `blend` share of each
# partition's depth interval the visibility fades linearly into the next cascade's
# (`blend=0.2`), at the price of a second lookup for the pixels in the band, and of a
# larger box for the next cascade (it must hold the band's pixels too). The crop is centred
# on the seam between cascades 0 and 1 on the sushi bar (MSM, 2 cascades of a coarse map);
# cascade 0's pixels before the band are unchanged.

# %%
bar = sr.builtin_scene("sushi-bar")
kw = dict(partition="sdsm", cascades=2, shadow_size=size, shadow_filter="msm", shadow_blur=1.0)
seams = {b: sr.render(bar, L.width, L.height, blend=b, **kw) for b in (0.0, 0.2)}
k, z, s = seams[0.0].cascade, seams[0.0].gbuffer.view_depth, seams[0.0].shadows.splits
band = (k == 0) & (z > s[1] - 0.2 * (s[1] - s[0]))  # the last 20 % of cascade 0's depths
L.say(f"splits {np.round(s, 2)} m: {100 * band.mean():.1f} % of the pixels look up twice")
seam = np.argwhere((k[:, 1:] == 0) & (k[:, :-1] == 1) | (k[:, 1:] == 1) & (k[:, :-1] == 0))
at = tuple(seam[len(seam) // 2]) if len(seam) else (L.height // 2, L.width // 2)
at_seam = {"cascade of each pixel": crop(sr.views.cascade_to_rgb(k), at, window)}
for b, f in seams.items():
    at_seam[f"blend {b:g}" + (": a seam" if b == 0 else ": faded")] = crop(f.visibility, at, window)
L.show(grid(at_seam, cmap="gray", vmin=0, vmax=1, colorbar="visibility"), "blend")
