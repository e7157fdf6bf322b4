# %% [markdown]
# # Lesson 02 — From triangle ids to a G-buffer
#
# A deferred renderer first finds, per pixel, *which* triangle is visible and *where* on it
# (the visibility buffer), and only then interpolates the surface's attributes (the
# G-buffer) and shades. Here on the sushi bar, with `softrice.rasterize`,
# `softrice.build_gbuffer` and `softrice.deferred.shade`. Reference: Burns & Hunt, *The
# visibility buffer* (JCGT 2013).

# %%
import numpy as np
from _figures import grid
from _runtime import start

import softrice as sr
from softrice import images
from softrice.deferred import shade, to_display
from softrice.transforms import to_clip

L = start("02_visibility_buffer", width=640, height=360)
scene = sr.builtin_scene("sushi-bar")
geo, camera = scene.merged(), scene.camera

# %% [markdown]
# ## Step 1 — The visibility buffer
#
# Every vertex goes through the camera's view and projection matrices into clip space, and
# `rasterize` keeps per pixel only the window depth, the index of the nearest triangle and
# its barycentrics. No colour, normal or texture is touched yet.

# %%
clip = to_clip(geo.positions, camera.view_projection(L.width / L.height))
r = sr.rasterize(clip, geo.faces, L.width, L.height)
covered = r.triangle >= 0
mesh = np.where(covered, geo.face_mesh[np.maximum(r.triangle, 0)], -1)
L.say(f"{geo.triangle_count:,} triangles in {len(scene.meshes)} meshes; "
      f"{len(np.unique(r.triangle[covered])):,} of them visible")  # fmt: skip
L.show(grid({"triangle id": images.ids_to_rgb(r.triangle), "mesh id": images.ids_to_rgb(mesh)}),
       "visibility_buffer")  # fmt: skip

# %% [markdown]
# ## Step 2 — Perspective-correct barycentrics
#
# The barycentrics `b_k` of the pixel centre weight the triangle's vertex attributes:
# $a = b_0 a_0 + b_1 a_1 + b_2 a_2$. They must be *perspective-correct*: interpolating
# linearly on the screen (the wrong way, computed by hand below from the window positions)
# bends straight lines on a receding floor. A world-space checker shows the difference.


# %%
def interpolate(bary, attribute):
    out = np.full((*r.triangle.shape, attribute.shape[1]), np.nan)
    corners = attribute[geo.faces[r.triangle[covered]]]  # (K, 3, C)
    out[covered] = np.einsum("kj,kjc->kc", bary[covered], corners)
    return out


ndc = clip[:, :2] / clip[:, 3:]
xy = np.stack([(ndc[:, 0] + 1) / 2 * L.width, (1 - ndc[:, 1]) / 2 * L.height], axis=1)
col, row = np.meshgrid(np.arange(L.width) + 0.5, np.arange(L.height) + 0.5)
p = np.stack([col, row], axis=-1)[covered]
a, b, c = (xy[geo.faces[r.triangle[covered], k]] for k in range(3))


def cross(u, v, q):  # the edge function of lesson 01, for many triangles at once
    return (v[:, 0] - u[:, 0]) * (q[:, 1] - u[:, 1]) - (v[:, 1] - u[:, 1]) * (q[:, 0] - u[:, 0])


screen = np.full((L.height, L.width, 3), np.nan)
with np.errstate(divide="ignore", invalid="ignore"):
    lam = np.stack([cross(b, c, p), cross(c, a, p), cross(a, b, p)], 1)
    screen[covered] = lam / cross(a, b, c)[:, None]
right, wrong = interpolate(r.bary, geo.positions), interpolate(screen, geo.positions)


def checker(position, period=0.5):
    cells = np.floor(position[..., 0] / period) + np.floor(position[..., 2] / period)
    return np.where(covered, cells % 2, np.nan)


near = slice(L.height // 2, None)  # the lower half: the floor close to the camera
shown = {
    "barycentrics as RGB": np.nan_to_num(r.bary[near]),
    "checker, perspective-correct": checker(right)[near],
    "checker, screen-space (wrong)": checker(wrong)[near],
}
L.show(grid(shown, cmap="gray"), "barycentrics")

# %% [markdown]
# ## Step 3 — The G-buffer
#
# `build_gbuffer` does for every attribute what step 2 did for the position: world position,
# normal (flipped to face the camera), albedo and view depth per pixel. Every later stage
# (shadows, obscurance, shading) reads these images instead of the triangles.

# %%
g = sr.build_gbuffer(r, geo, camera.view, eye=camera.position)
L.say(f"largest difference between step 2's positions and the G-buffer's: "
      f"{np.nanmax(np.abs(g.position - right)):.1e} m")  # fmt: skip
lo, hi = scene.bounds()
with np.errstate(invalid="ignore", divide="ignore"):
    log_depth = np.log(g.view_depth)
shown = {
    "world position (xyz as RGB)": np.nan_to_num((g.position - lo) / (hi - lo)),
    "normal": images.normals_to_rgb(g.normal),
    "albedo": images.albedo_to_rgb(g.albedo),
    "log view depth": log_depth,
}
L.show(grid(shown, columns=2, cmap="gray_r"), "gbuffer", key=True)

# %% [markdown]
# ## Step 4 — Deferred shading
#
# With no shadows yet, each pixel is lit by the sun's Lambert term plus a sky term:
# $c = \rho\,(a\,(1 - o) + E \max(0, n \cdot l)\,v)$ with visibility $v = 1$ and
# obscurance $o = 0$ here. Lessons 03-12 compute the visibility that
# multiplies the sun's term, lessons 13-15 the obscurance that multiplies the ambient one,
# and lesson 16 puts them together.

# %%
linear = shade(g, scene.light)
L.show(grid({"shaded, no shadows": to_display(linear, background=images.BACKGROUND)}), "shaded")
