# %% [markdown]
# # Lesson 01 — Triangles: edge functions, the top-left rule, sub-pixel snapping, the z-buffer
#
# How a GPU, and `softrice.rasterize`, decides which pixels a triangle covers. We place
# triangles directly in window pixels (x right, y down; pixel (i, j) covers
# `[j, j+1) x [i, i+1)`, its centre is `(j + 0.5, i + 0.5)`) and hand them to the library
# through `softrice.transforms.window_to_clip`. References: Pineda, *A parallel algorithm for
# polygon rasterization* (SIGGRAPH 1988); the Direct3D 11 rasterization rules.

# %%
import matplotlib.pyplot as plt
import numpy as np
from _figures import finish, key, panels, pixels, polygon
from _runtime import start

import softrice as sr
from softrice.raster import SAMPLE_POSITIONS, SUBPIXEL
from softrice.transforms import window_to_clip

L = start("01_triangles", width=16, height=12, small=(12, 9))
W, H = L.width, L.height
DPI = 200  # the enlarged pixel grids' thin lines need more than 100 dpi
OWNER = {"no triangle (-1)": "white", "triangle 0": "tab:blue", "triangle 1": "tab:orange"}


def owners(ids):
    """Triangle ids (-1, 0, 1) as the colours of OWNER."""
    from matplotlib.colors import to_rgb

    return np.array([to_rgb(c) for c in OWNER.values()])[np.asarray(ids) + 1]


def coverage(xy, faces=((0, 1, 2),), samples=1):
    """How many of the triangles cover each pixel centre (softrice.coverage_count)."""
    return sr.coverage_count(window_to_clip(xy, W, H), np.array(faces), W, H, samples=samples)


# %% [markdown]
# ## Step 1 — Edge functions
#
# For an edge from `a` to `b` the edge function
#
# $$E_{ab}(p) = (b_x - a_x)(p_y - a_y) - (b_y - a_y)(p_x - a_x)$$
#
# is zero on the line through `a` and `b`, positive on one side, negative on the other. With
# the vertices ordered so the area is positive (clockwise on a y-down screen), a pixel centre
# is inside when all three are `>= 0`. Divided by twice the area, `E_k` is the screen-space
# barycentric coordinate of the vertex opposite its edge.

# %%
tri = np.array([[2.3, 1.4], [14.1, 5.2], [5.6, 10.7]]) * [W / 16, H / 12]
col, row = np.meshgrid(np.arange(W) + 0.5, np.arange(H) + 0.5)


def edge(a, b):
    return edge_at(a, b, 0.0, 0.0)


def edge_at(a, b, dx, dy):
    """E_ab at every pixel's centre moved by (dx, dy) pixels."""
    return (b[0] - a[0]) * (row + dy - a[1]) - (b[1] - a[1]) * (col + dx - a[0])


E = [edge(tri[(k + 1) % 3], tri[(k + 2) % 3]) for k in range(3)]
inside_by_hand = np.all(np.stack(E) >= 0, axis=0)
library = coverage(tri)
L.say(f"covered by hand: {inside_by_hand.sum()}, by softrice: {library.sum()}")

fig, axes = panels(4, (H, W), dpi=DPI)
lim = np.abs(E).max()
for k, ax in enumerate(axes[:3]):
    pixels(ax, E[k], "coolwarm", -lim, lim, f"E{k} (red > 0, blue < 0)")
pixels(axes[3], library, "gray", 0, 1, "all three >= 0: covered")
for ax in axes:
    polygon(ax, tri, "k")
L.show(finish(fig), "edge_functions")

# %% [markdown]
# ## Step 2 — The top-left rule
#
# Two triangles share the diagonal of a square whose corners lie on pixel centres. A centre
# on the shared edge has `E = 0` for both. The naive rule "inside when `E >= 0`" draws it
# twice (a seam under blending). The top-left rule breaks the tie: a centre exactly on an
# edge belongs to the triangle only if that edge is a *top* edge (horizontal, triangle below)
# or a *left* edge (going up in clockwise order). Each shared edge is top/left for at most one
# of its two triangles, so each centre is drawn exactly once.

# %%
n = max(2, min(W, H) - 4)
x0, y0 = (W - n) // 2 + 0.5, (H - n) // 2 + 0.5
quad = np.array([[x0, y0], [x0 + n, y0], [x0 + n, y0 + n], [x0, y0 + n]])
faces = [(0, 1, 2), (0, 2, 3)]
naive = sum(np.all(np.stack([edge(t[(k + 1) % 3], t[(k + 2) % 3]) for k in range(3)]) >= 0, 0)
            for t in quad[np.array(faces)])  # fmt: skip
top_left = coverage(quad, faces)
owner = sr.rasterize(window_to_clip(quad, W, H), np.array(faces), W, H).triangle
L.say(f"naive: {(naive == 2).sum()} centres covered twice; top-left: max count "
      f"{top_left.max()}, {top_left.sum()} pixels = n x n = {n * n}")  # fmt: skip

fig, axes = panels(3, (H, W), dpi=DPI)
pixels(axes[0], naive, "magma", 0, 2, "naive E >= 0: bright = twice")
pixels(axes[1], top_left, "magma", 0, 2, "top-left rule: once")
pixels(axes[2], owners(owner), title="which triangle owns the pixel")
key(axes[0], {"0 times": "black", "once": plt.get_cmap("magma")(0.5), "twice": "#fcfdbf"})
key(axes[2], OWNER)
for ax, colour in zip(axes, "wwk", strict=True):
    for t in quad[np.array(faces)]:
        polygon(ax, t, colour)
L.show(finish(fig), "top_left_rule", key=True)

# %% [markdown]
# ## Step 3 — Sub-pixel snapping
#
# The rasterizer rounds every vertex to a fixed-point grid of `1/SUBPIXEL` = 1/256 pixel
# before it evaluates edge functions in integers. The edge functions are then exact (no two
# triangles disagree on a shared edge because of rounding), and a triangle moves in steps of
# 1/256 pixel: a thin sliver moved down by a tenth of a pixel changes which centres it
# covers, but never by accident.

# %%
sliver = np.array([[1.3, 0.3 * H], [W - 1.2, 0.42 * H], [W - 1.7, 0.5 * H]])
offsets = [0.0, 0.1, 0.2, 0.3, 0.4]
y = sliver[0, 1] + 0.1
snapped = np.floor(y * SUBPIXEL + 0.5) / SUBPIXEL
L.say(f"y = {y:.4f} is snapped to {snapped:.8f} = {round(snapped * SUBPIXEL)}/{SUBPIXEL} "
      f"(error {snapped - y:+.6f} px, at most 1/512)")  # fmt: skip

fig, axes = panels(len(offsets) + 1, (H, W), columns=3, dpi=DPI)
covers = [coverage(sliver + [0.0, dy]) for dy in offsets]
for k, (ax, dy) in enumerate(zip(axes, offsets, strict=False)):
    changed = covers[k] != covers[k - 1] if k else np.zeros_like(covers[k], bool)
    what = f": {changed.sum()} centres change" if k else ""
    pixels(ax, covers[k], "gray", 0, 1, f"moved down {dy:.1f} px{what}")
    ax.scatter(col[changed], row[changed], s=40, facecolors="none", edgecolors="tab:red")
    polygon(ax, sliver + [0.0, dy], "tab:orange")
ax, x = axes[-1], sliver[0, 0]  # the 1/256 grid around the first vertex, moved down 0.1 px
for t in np.arange(-4, 5) / SUBPIXEL:
    ax.axvline(np.round(x * SUBPIXEL) / SUBPIXEL + t, color="0.8", linewidth=0.5)
    ax.axhline(snapped + t, color="0.8", linewidth=0.5)
ax.plot(x, y, "o", color="tab:orange", label="vertex")
ax.plot(np.round(x * SUBPIXEL) / SUBPIXEL, snapped, "x", color="k", label="snapped")
ax.set(xlim=(x - 4 / SUBPIXEL, x + 4 / SUBPIXEL), ylim=(y + 4 / SUBPIXEL, y - 4 / SUBPIXEL),
       xticks=[], yticks=[], title="the 1/256-pixel grid at vertex 0")  # fmt: skip
ax.legend(fontsize=7, loc="lower right")
L.show(finish(fig), "snapping")

# %% [markdown]
# ## Step 4 — The z-buffer
#
# Two triangles pierce each other. `rasterize` interpolates each one's depth at every
# pixel centre and keeps the nearest: the visible triangle changes along the line where
# they cross. `RasterResult.triangle` is the visibility buffer that lesson 02 turns into a
# G-buffer.

# %%
a = window_to_clip([[1, 1], [W - 1, H / 2], [1, H - 1]], W, H, z=[-0.5, 0.5, -0.5])
b = window_to_clip([[W - 1, 1], [1, H / 2], [W - 1, H - 1]], W, H, z=[-0.5, 0.5, -0.5])
r = sr.rasterize(np.vstack([a, b]), np.array([[0, 1, 2], [3, 4, 5]]), W, H)

fig, axes = panels(2, (H, W), dpi=DPI)
pixels(axes[0], np.where(r.triangle >= 0, r.depth, np.nan), "viridis", title="window depth")
pixels(axes[1], owners(r.triangle), title="nearest triangle per pixel")
plt.colorbar(axes[0].images[0], ax=axes[0], shrink=0.8, label="depth (white: no triangle)")
key(axes[1], OWNER)
L.show(finish(fig), "z_buffer")

# %% [markdown]
# ## Step 5 — Multisampling: four coverage samples per pixel
#
# With `samples=4` coverage is tested at four points of each pixel instead of its centre
# (Direct3D's rotated grid, `raster.SAMPLE_POSITIONS`, in 1/16 pixel), with the same edge
# functions and the same top-left rule. The share of covered samples, in steps of 1/4, is
# how much of an edge pixel the triangle gets when the shaded colours are averaged (the
# *resolve*, lesson 16's last step); only pixels on an edge are partly covered.

# %%
offsets16 = np.array(SAMPLE_POSITIONS[4]) / 16.0  # (dx, dy) from the pixel centre
msaa = coverage(tri, samples=4)  # (4, H, W) counts
msaa_by_hand = [np.all(np.stack([edge_at(tri[(k + 1) % 3], tri[(k + 2) % 3], dx, dy)
                                 for k in range(3)]) >= 0, 0) for dx, dy in offsets16]  # fmt: skip
share = msaa.mean(axis=0)
L.say(f"edge pixels (0 < share < 1): {int(((share > 0) & (share < 1)).sum())} of "
      f"{int((share > 0).sum())} touched")  # fmt: skip
fig, axes = panels(1, (H, W), dpi=DPI)
pixels(axes[0], share, "gray", 0, 1, "share of the 4 samples covered")
for k, ((dx, dy), covered) in enumerate(zip(offsets16, msaa, strict=True)):
    axes[0].scatter((col + dx)[covered > 0], (row + dy)[covered > 0], s=4, c="tab:orange",
                    label=None if k else "a covered sample")  # fmt: skip
polygon(axes[0], tri, "tab:orange")
bar = plt.colorbar(axes[0].images[0], ax=axes[0], shrink=0.8, ticks=[0, 0.25, 0.5, 0.75, 1])
bar.set_label("share covered (steps of 1/4)")
axes[0].legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.01), frameon=False)
L.show(finish(fig), "msaa_coverage")
