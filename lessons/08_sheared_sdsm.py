# %% [markdown]
# # Lesson 08 — Sheared SDSM: making the ground a plane of constant depth
#
# The seed talk's last SDSM slide (2.10) proposes, as an "immature" idea without a source,
# to make the shadow map's near and far planes horizontal for flat scenes under an inclined
# sun. softrice reads it as a shear of light space
# ([docs/techniques.md](../docs/techniques.md#sheared-sdsm)):
#
# $$z' = z + s_x x + s_y y, \qquad (s_x, s_y) = (n_x, n_y) / n_z,$$
#
# with $n$ the world's up in light space. x and y stay, so every texel still looks along
# the light and the depth order along each ray is kept; the ground becomes a plane of
# constant $z'$, and $z' = h / \sin e$ for a point at height $h$ under a sun at elevation
# $e$. Where it helps and where it hurts, over sun elevations and depth precisions, is
# measured in [benchmarks/RESULTS.md](../benchmarks/RESULTS.md).

# %%
import matplotlib.pyplot as plt
import numpy as np
from _figures import chart, finish, grid
from _runtime import start

import softrice as sr
from softrice import reference
from softrice.shadows.cascades import shear_matrix
from softrice.shadows.lightspace import light_basis, to_light_space

L = start("08_sheared_sdsm", width=640, height=360)
scene = sr.builtin_scene("sushi-bar")
m, size = 4, 128 if L.small else 512
frames = {p: sr.render(scene, L.width, L.height, partition=p, cascades=m, shadow_size=size,
                       shadow_filter="hard") for p in ("sdsm", "sheared-sdsm")}  # fmt: skip

# %% [markdown]
# ## Step 1 — The shear, by hand
#
# Take the light basis $R$ (lesson 04) and the world's up in light space, $n = R\,(0, 1, 0)$.
# The ground $n \cdot p = c$ reads $z = (c - n_x x - n_y y) / n_z$, so adding
# $s_x x + s_y y$ with $s = (n_x, n_y)/n_z$ makes $z' = c / n_z$ the same all over it. Seen
# from the side (light x against depth), the samples the camera sees lie on a slope before
# and flat after.

# %%
camera, sun = scene.camera, scene.light.direction
R = light_basis(sun, camera.forward, camera.up)
n = R @ [0.0, 1.0, 0.0]
s = n[:2] / n[2]
library = shear_matrix(R)
L.say(f"(s_x, s_y) by hand = {np.round(s, 4)}, shear_matrix row z = {np.round(library[2], 4)}")
g = frames["sdsm"].gbuffer
p = to_light_space(g.position[g.mask][:: 1 if L.small else 5], R)
sheared = p[:, 2] + p[:, :2] @ s
fig, axes = plt.subplots(1, 2, figsize=(9.6, 3.2), dpi=100)
for ax, (name, z) in zip(axes, {"before: z": p[:, 2], "after: z' = z + s·(x, y)": sheared}.items(),
                         strict=True):  # fmt: skip
    ax.scatter(p[:, 0], z, s=0.3, c=z, cmap="viridis")
    ax.set_title(f"{name}: depth spread {np.ptp(z):.1f} m", fontsize=9)
    ax.set_xlabel("light-space x (m)")
axes[0].set_ylabel("depth toward the sun (m)")
L.show(finish(fig), "side_view", key=True)

# %% [markdown]
# ## Step 2 — Depth range per cascade
#
# Each cascade's depth range is what its window depth 0..1 spreads over. With the ground
# flat in $z'$, the far cascades of a flat scene shrink from tens of metres to a few: the
# sheared map is a height map, as deep as the tallest caster over $\sin e$.

# %%
series = {name: [c.depth_range for c in f.shadows.cascades] for name, f in frames.items()}
for name, r in series.items():
    L.say(f"{name:13s} depth range per cascade: {np.round(r, 1)} m")
fig = chart(range(m), series, "cascade", "depth range (m)", logy=True)
L.show(fig, "depth_ranges")

# %% [markdown]
# ## Step 3 — Does it help? One measurement
#
# With float32 maps and the default bias both schemes have depth precision to spare, so at
# the scene's own sun they agree with the truth about equally; the shear pays off only with
# short precision, and hurts under a low sun, where $z' = h / \sin e$ stretches tall
# casters and sun-facing walls get $1/\sin^2 e$ times steeper (the sweeps:
# [benchmarks/RESULTS.md](../benchmarks/RESULTS.md)).

# %%
truth = reference.ray_traced_visibility(scene, g)
shown = {}
for name, f in frames.items():
    wrong = reference.visibility_disagreement(f.visibility, truth)
    L.say(f"{name:13s} disagrees with the truth on {100 * wrong:.2f} % of pixels")
    shown[f"{name}: {100 * wrong:.2f} % wrong"] = np.abs(f.visibility - truth)
L.show(grid(shown, cmap="magma", vmin=0, vmax=1, colorbar="|visibility - truth|"), "errors")
