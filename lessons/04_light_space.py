# %% [markdown]
# # Lesson 04 — Light space: the rotation a sun's shadow map is rendered in
#
# A directional light has no position, only a direction. Its shadow maps are orthographic
# boxes in *light space*: a rotation of the world with z toward the light. The seed talk
# (slide 2.2) fixes the turn about z too: rotate the light direction onto Z, then rotate,
# about Z, the camera's projected Z axis onto X. softrice's `lightspace.light_basis` is that
# rotation ([docs/techniques.md](../docs/techniques.md#light-space)).

# %%
import matplotlib.pyplot as plt
import numpy as np
from _figures import boxes, chart, finish
from _runtime import start

import softrice as sr
from softrice.shadows import lightspace
from softrice.shadows.cascades import slice_corners
from softrice.shadows.splits import practical_splits

L = start("04_light_space", width=640, height=360)
scene = sr.builtin_scene("sushi-bar")
camera, sun = scene.camera, np.asarray(scene.light.direction, np.float64)
aspect = L.width / L.height

# %% [markdown]
# ## Step 1 — The slide's two rotations
#
# $R_1$ turns the direction *toward* the light, $-d$, onto $+z$ (Rodrigues' formula about
# $-d \times z$). $R_2$ turns, about $z$, the camera's forward (after $R_1$) onto the x-z
# plane with $x > 0$. The basis is $R = R_2 R_1$; its rows are light-space x, y, z in world.
# From the light, the camera's view then runs to the right.

# %%
to_light, z = -sun / np.linalg.norm(sun), np.array([0.0, 0.0, 1.0])
v, c = np.cross(to_light, z), to_light @ z
K = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
R1 = np.eye(3) + K + K @ K / (1 + c)
f = R1 @ camera.forward
a = np.arctan2(f[1], f[0])
R2 = np.array([[np.cos(a), np.sin(a), 0], [-np.sin(a), np.cos(a), 0], [0, 0, 1]])
R = R2 @ R1
library = lightspace.light_basis(sun, camera.forward, camera.up)
L.say(
    f"max |R2 R1 - light_basis| = {np.abs(R - library).max():.1e}; "
    f"R @ forward = {np.round(R @ camera.forward, 3)}"
)

frame = sr.render(scene, L.width // 2, L.height // 2, shadow_filter=None)
FAR = 60.0  # the first 60 m of the 215 m frustum: where the shadows are seen
g = frame.gbuffer
seen = g.position[g.mask & (g.view_depth < FAR)][:: 1 if L.small else 3]
corners = slice_corners(camera, aspect, camera.near, FAR)
EDGES = [(k, (k + 1) % 4) for k in range(4)] + [(k + 4, (k + 1) % 4 + 4) for k in range(4)]
EDGES += [(k, k + 4) for k in range(4)]


def from_light(ax, basis, title):
    p, q = lightspace.to_light_space(seen, basis), lightspace.to_light_space(corners, basis)
    points = ax.scatter(p[:, 0], p[:, 1], c=p[:, 2], s=1, cmap="viridis", linewidths=0)
    for k, (i, j) in enumerate(EDGES):
        ax.plot(q[[i, j], 0], q[[i, j], 1], color="tab:orange", linewidth=1,
                label="view frustum to 60 m" if k == 0 else None)  # fmt: skip
    ax.set_aspect("equal")
    ax.set_title(title, fontsize=9)
    ax.set_xlabel("light-space x (m)")
    ax.set_ylabel("light-space y (m)")
    return points


fig, ax = plt.subplots(figsize=(5.0, 4.8), dpi=100)
points = from_light(ax, R, "the first 60 m the camera sees, from the sun")
fig.colorbar(points, ax=ax, shrink=0.8, label="light-space z (m, toward the sun)")
ax.legend(loc="upper left", fontsize=8, frameon=False)
L.show(finish(fig), "frustum_from_light", key=True)

# %% [markdown]
# ## Step 2 — Why the turn about z matters
#
# Any rotation with z toward the light gives correct shadows; but the boxes that cascades
# fit around slices of the view frustum are axis-aligned in light space. A naive basis (the
# world X axis made perpendicular to the light) turns the frustum diagonally across them,
# so each box must be larger for the same slice, and each texel covers more ground.

# %%
X = np.array([1.0, 0.0, 0.0]) - to_light[0] * to_light
naive = np.stack([X / np.linalg.norm(X), np.cross(to_light, X / np.linalg.norm(X)), to_light])
splits = practical_splits(camera.near, FAR, 4)
fig, axes = plt.subplots(1, 2, figsize=(8.0, 3.2), dpi=100)
for ax, (name, basis) in zip(axes, {"the seed's basis": R, "naive basis": naive}.items(),
                             strict=True):  # fmt: skip
    from_light(ax, basis, name)
    slices = [lightspace.to_light_space(slice_corners(camera, aspect, n, f), basis)
              for n, f in zip(splits[:-1], splits[1:], strict=True)]  # fmt: skip
    rects = [(s.min(0), s.max(0)) for s in slices]
    area = sum(float(np.prod((hi - lo)[:2])) for lo, hi in rects)
    boxes(ax, rects, plt.cm.tab10.colors)
    ax.set_title(f"{name}: 4 slice boxes, {area:,.0f} m² in all", fontsize=9)
    ax.autoscale_view()
    L.say(f"{name:16s} boxes of the 4 slices to 60 m: {area:8.1f} m²")
L.show(finish(fig), "naive_basis")

# %% [markdown]
# ## Step 3 — The degenerate case: the camera looking along the light
#
# When the camera's forward is parallel to the light, its projection across the light is
# zero and "onto X" is undefined. A naive rule flips x by 180° as the forward passes through
# the light direction: the shadow maps would spin. `light_basis` blends in the camera's up
# within `BLEND_DEGREES` of the axis, so x turns smoothly.

# %%
t = np.linspace(-4.0, 4.0, 400)
about = np.cross(sun, [0.0, 0.0, 1.0])
about /= np.linalg.norm(about)
turns = np.radians(t)[:, None]
forwards = np.cos(turns) * sun + np.sin(turns) * np.cross(about, sun)
ref = lightspace.light_basis(sun, forwards[0], camera.up)[0]


def angle(x):
    return np.degrees(np.arccos(np.clip(x @ ref, -1, 1)))


seed_x = np.array([lightspace.light_basis(sun, f, camera.up)[0] for f in forwards])
proj = forwards - (forwards @ sun)[:, None] * sun
naive_x = proj / np.linalg.norm(proj, axis=1, keepdims=True)
series = {"light_basis (blended)": angle(seed_x), "naive: projected forward": angle(naive_x)}
L.show(chart(t, series, "forward's angle from the light direction (°)",
             "turn of light-space x (°)", marker=None), "degenerate")  # fmt: skip
