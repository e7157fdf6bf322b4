# %% [markdown]
# # Lesson 03 — A shadow map: depth from the sun, the hard comparison, acne, PCF
#
# A shadow map is the scene rendered from the light, keeping only depth. A point the camera
# sees is lit when nothing in the map lies between it and the sun. Reference: Williams,
# *Casting curved shadows on curved surfaces* (SIGGRAPH 1978); Reeves, Salesin & Cook,
# *Rendering antialiased shadows with depth maps* (SIGGRAPH 1987) for PCF.

# %%
import dataclasses

import numpy as np
from _figures import crop, dilate, grid
from _runtime import start

import softrice as sr
from softrice import images, reference
from softrice.shadows.cascades import cascade_visibility
from softrice.shadows.pcf import Bias
from softrice.transforms import to_clip
from softrice.views import display_image

L = start("03_shadow_map", width=640, height=360)
scene = sr.builtin_scene("box-on-plane")
size = 128 if L.small else 512

# %% [markdown]
# ## Step 1 — The depth map from the sun
#
# `render(..., cascades=1)` fits one light-space box (lesson 04) around everything the
# camera sees and rasterizes the scene into it with an orthographic projection: a
# `size x size` depth buffer whose texel `D` is the window depth of the surface nearest the
# sun (0 at the box's sun-side face, 1 at its far face).

# %%
frame = sr.render(scene, L.width, L.height, cascades=1, shadow_size=size, shadow_filter="hard")
c = frame.shadows.cascades[0]
L.say(f"one texel = {100 * c.texel_world:.1f} cm, depth range {c.depth_range:.1f} m")
L.show(grid({"shadow map (white = near the sun)": images.depth_to_grey(c.depth),
             "camera view": display_image(frame)},
            legend={"no surface (sky)": images.BACKGROUND}), "depth_map")  # fmt: skip

# %% [markdown]
# ## Step 2 — The hard comparison
#
# The cascade's matrix takes the G-buffer point `p` to light clip space: its x, y pick the
# texel, its z is `p`'s own window depth `d(p)`. The point is lit when
#
# $$\mathrm{lit}(p) = [\, d(p) - \text{bias} \le D(\mathrm{texel}(p)) \,].$$
#
# We do it by hand (constant bias only) and ask the library for the same; the truth is one
# ray per pixel toward the sun (`reference.ray_traced_visibility`).

# %%
g, sun = frame.gbuffer, scene.light.direction
bias = Bias(constant=0.01, slope=0.0, normal=0.0)  # 1 % of the depth range
clip = to_clip(g.position.reshape(-1, 3), c.matrix).reshape(*g.mask.shape, 4)
ndc = clip[..., :3] / clip[..., 3:]
u, v, d = (ndc[..., 0] + 1) / 2 * c.size, (1 - ndc[..., 1]) / 2 * c.size, (ndc[..., 2] + 1) / 2
i = np.clip(np.floor(np.nan_to_num(v)), 0, c.size - 1).astype(int)
j = np.clip(np.floor(np.nan_to_num(u)), 0, c.size - 1).astype(int)
facing = np.nan_to_num(g.normal @ -sun) > 0  # faces turned away are in their own shadow
by_hand = np.where(g.mask, (d - bias.constant <= c.depth[i, j]) & facing, np.nan)
library = cascade_visibility(g, frame.shadows, sun, "hard", bias=bias)
agree = np.mean(by_hand[g.mask] == library[g.mask])
truth = reference.ray_traced_visibility(scene, g)
wrong = reference.visibility_disagreement(library, truth)
off = (library >= 0.5) != (truth >= 0.5)
at_edges = np.mean(reference.shadow_edge_mask(truth, 2)[off]) if off.any() else 1.0
L.say(f"by hand = library on {100 * agree:.2f} % of pixels; {100 * wrong:.2f} % disagree "
      f"with the truth, {100 * at_edges:.0f} % of those within 2 px of an edge")  # fmt: skip
relief = 0.3 + 0.7 * np.clip(g.normal @ -sun, 0, 1)  # N . L, so the box stays readable
marked = np.repeat((relief * np.nan_to_num(library, nan=0.5))[..., None], 3, axis=2)
marked[dilate(off, 2)] = (1.0, 0.1, 0.1)  # grown by 2 px, so that single pixels show
marked[~g.mask] = images.BACKGROUND
shown = {"by hand": relief * by_hand, "softrice": relief * library}
shown |= {
    "ray-traced truth": relief * truth,
    f"disagreement (red, enlarged): {off.sum()} px": marked,
}
L.show(
    grid(shown, columns=2, cmap="gray", vmin=0, vmax=1, colorbar="lit x (0.3 + 0.7 N.L)"),
    "comparison",
    key=True,
)

# %% [markdown]
# ## Step 3 — Acne and peter panning
#
# Under a grazing sun one texel covers a long stretch of a plane whose depth changes across
# it: with no bias half the plane shadows itself in stripes (*acne*). The default
# `Bias(slope=1, normal=0.25)` moves the comparison by `slope · tan θ` texels of depth and
# the point `normal` texels along its normal, which removes the acne. Too much bias pushes
# the shadow away from its caster: the box seems to float (*peter panning*).

# %%
e = np.radians(12.0)
d0 = np.array([sun[0], 0.0, sun[2]]) / np.hypot(sun[0], sun[2])
grazing = dataclasses.replace(scene, light=dataclasses.replace(
    scene.light, direction=np.cos(e) * d0 + [0.0, -np.sin(e), 0.0]))  # fmt: skip
biases = {
    "no bias: acne": Bias(0.0, 0.0, 0.0),
    "default Bias()": Bias(),
    "too much bias: peter panning": Bias(constant=0.02, slope=8.0, normal=4.0),
}
shown = {}
for name, b in biases.items():
    f = sr.render(grazing, L.width, L.height, cascades=1, shadow_size=size // 2,
                  shadow_filter="hard", bias=b)  # fmt: skip
    wrong_b = reference.visibility_disagreement(
        f.visibility, reference.ray_traced_visibility(grazing, f.gbuffer)
    )
    L.say(f"{name:30s} disagrees with the truth on {100 * wrong_b:5.2f} % of pixels")
    shown[name] = display_image(f)
L.show(grid(shown), "biases")

# %% [markdown]
# ## Step 4 — Percentage-closer filtering
#
# The hard comparison is binary, so the edge is a staircase of texels. PCF averages the
# comparison (not the depths!) over a kernel of taps around the texel: a box of
# `(2r+1)²` taps, or a Poisson disk rotated per pixel, which turns banding into noise.

# %%
edge = np.argwhere(reference.shadow_edge_mask(truth, 1))
centre = tuple(edge[len(edge) // 2]) if len(edge) else (L.height // 2, L.width // 2)
filters = {
    "hard": {"shadow_filter": "hard"},
    "PCF box r=1.5": {"pcf_kernel": "box", "pcf_radius": 1.5},
    "PCF Poisson r=1.5": {"pcf_kernel": "poisson", "pcf_radius": 1.5},
}
zoom = {}
for name, kw in filters.items():
    f = sr.render(scene, L.width, L.height, cascades=1, shadow_size=size // 2, **kw)
    zoom[name] = crop(f.visibility, centre, (L.height // 4, L.width // 4))
L.show(grid(zoom, cmap="gray", vmin=0, vmax=1, colorbar="visibility"), "pcf")

# %% [markdown]
# ## Step 5 — The receiver's own plane, bilinear taps, a radius in metres
#
# A wide kernel reaches texels far from the pixel, where the surface's depth has moved on:
# the slope bias must grow with the reach, and then the contact shadows of thin casters go
# (peter panning). The receiver-plane depth bias (Isidoro, *Shadow mapping: GPU-based tips
# and techniques*, GDC 2006) compares each tap against the receiver's tangent plane at the
# texel it reads, so it needs no slope bias: on the sushi bar (4 cascades, truth
# ray-traced; leaks counted away from the true shadow edges) it ends most of the leaks
# (at 640 x 360 and 512²: from 4.9 % of the shadowed pixels to 0.4 %); the default's are
# mostly on the side wall beside its posts, a few under plates and cups.
# Bilinear taps smooth the edge a little more; a radius in metres (`radius_m`) gives the
# penumbra one width in every cascade instead of one width in texels. The panels are
# enlarged around the default's leaks (red: shadowed in the truth, lit here; grey: the
# visibility).

# %%
bar = sr.builtin_scene("sushi-bar")
f = sr.render(bar, L.width, L.height, cascades=4, shadow_size=size, shadow_filter="hard")
bar_truth = reference.ray_traced_visibility(bar, f.gbuffer)
facing = reference.lit_facing_mask(f.gbuffer, bar.light)
plane = Bias(0.0, 0.0, 0.25, receiver_plane=True)  # no constant, no slope bias
options = {"constant + slope (default)": dict(bias=Bias()), "receiver plane": dict(bias=plane),
           "plane + bilinear taps": dict(bias=plane, tap="bilinear"),
           "radius 2 cm (in metres)": dict(radius_m=0.02)}  # fmt: skip
scores, shown = {}, {}
for name, kw in options.items():
    v = cascade_visibility(f.gbuffer, f.shadows, bar.light.direction, "pcf", radius=1.5, **kw)
    scores[name] = (reference.visibility_disagreement(v, bar_truth, mask=facing),
                    reference.light_leak(v, bar_truth, edge_radius=2, mask=facing))  # fmt: skip
    L.say(f"{name:28s} wrong {100 * scores[name][0]:5.2f} %, leaks {100 * scores[name][1]:5.2f} %")
    leaks = facing & (bar_truth < 0.5) & (v >= 0.5) & ~reference.shadow_edge_mask(bar_truth, 2)
    marked = np.repeat(np.nan_to_num(v, nan=0.5)[..., None], 3, axis=2)
    marked[leaks], marked[~f.gbuffer.mask] = (1.0, 0.1, 0.1), images.BACKGROUND
    shown[f"{name}: leaks {100 * scores[name][1]:.1f} %"] = marked
    if len(shown) == 1:  # the crop: around the default's leaks
        spot = np.median(np.argwhere(leaks), 0) if leaks.any() else (L.height / 2, L.width / 2)
shown = {k: crop(p, tuple(int(x) for x in spot), (L.height // 3, L.width // 3))
         for k, p in shown.items()}  # fmt: skip
legend = {"leak (shadowed in the truth, lit here)": (1.0, 0.1, 0.1)}
L.show(grid(shown, columns=2, colorbar=None, legend=legend), "plane_bias")
