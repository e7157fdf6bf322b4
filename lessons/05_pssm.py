# %% [markdown]
# # Lesson 05 — Parallel-split shadow maps (PSSM)
#
# One shadow map for a 200 m sushi bar spends as many texels on the far end as on the seat
# you sit on, although the near metre fills most of the screen. PSSM (Zhang, Sun, Xu & Lo,
# *Parallel-split shadow maps for large-scale virtual environments*, VRCIA 2006; slide 2.3)
# cuts the camera frustum along its view axis into slices and gives each its own map. The
# error of every scheme against ray-traced truth is in
# [benchmarks/RESULTS.md](../benchmarks/RESULTS.md) (`softrice tradeoff`).

# %%
import numpy as np
from _figures import chart, grid
from _runtime import start

import softrice as sr
from softrice import images
from softrice.shadows import splits
from softrice.views import CASCADE_COLOURS, cascade_to_rgb, display_image

L = start("05_pssm", width=640, height=360)
scene = sr.builtin_scene("sushi-bar")
near, far, m = scene.camera.near, scene.camera.far, 4
size = 128 if L.small else 1024

# %% [markdown]
# ## Step 1 — Where to split
#
# Split $i$ of $m$ between the near and far planes $n$ and $f$:
#
# $$C_i = \lambda\, n\, (f/n)^{i/m} + (1 - \lambda)\,(n + (f - n)\, i/m)$$
#
# $\lambda = 0$ is uniform (far too coarse near the eye), $\lambda = 1$ logarithmic (what
# perspective asks for, but its first slice is tiny), $\lambda = 0.5$ Zhang's practical
# blend. With $f/n = 4300$ as here, even the blend's first slice reaches 27 m: the
# near plane and the far plane the camera declares, not what it sees, decide the splits
# (lesson 06 fixes that).

# %%
i = np.arange(m + 1)
by_hand = {lam: lam * near * (far / near) ** (i / m) + (1 - lam) * (near + (far - near) * i / m)
           for lam in (0.0, 0.5, 1.0)}  # fmt: skip
library = {lam: splits.practical_splits(near, far, m, lam) for lam in by_hand}
L.say(f"practical splits (lam 0.5): {np.round(library[0.5], 2)} m")
L.say(f"max |by hand - practical_splits| = "
      f"{max(np.abs(by_hand[k] - library[k]).max() for k in by_hand):.1e} m")  # fmt: skip
series = {f"lam = {lam:g}": by_hand[lam] for lam in by_hand}
L.show(chart(i, series, "split index i", "view depth C_i (m)", logy=True), "splits")

# %% [markdown]
# ## Step 2 — Four cascades, four maps
#
# `render(partition="pssm", cascades=4)` fits one light-space box (lesson 04) around each
# slice and renders a map into it. Each pixel looks up the cascade whose slice holds its view
# depth: the colours below. We take the log splits ($\lambda = 1$; the blend would put
# nearly the whole picture into its first 27 m slice): the near maps cover a few metres
# each, the last one nearly 200 m.

# %%
frame = sr.render(scene, L.width, L.height, partition="pssm", cascades=m, shadow_size=size,
                  shadow_filter="hard", lam=1.0)  # fmt: skip
shown = {"image": display_image(frame), "cascade per pixel": cascade_to_rgb(frame.cascade)}
for c in frame.shadows.cascades:
    if not c.skipped:
        shown[f"map {c.index}: {c.near:.1f}-{c.far:.0f} m"] = images.depth_to_grey(c.depth)
legend = {f"cascade {k}": CASCADE_COLOURS[k] for k in range(m)}
legend["no surface / map not drawn"] = images.BACKGROUND
L.show(grid(shown, columns=3, legend=legend), "cascades", key=True)

# %% [markdown]
# ## Step 3 — Perspective aliasing: texels per pixel
#
# `texel_density` is the number of shadow-map texels that fall on one screen pixel. Below
# 1 one texel covers several pixels and the shadow edge turns into steps. With one map for
# the whole frustum the near floor gets a small fraction of a texel per pixel; four
# cascades give the near slices their own map.

# %%
density = {}
for k in (1, m):
    f = sr.render(scene, L.width, L.height, partition="pssm", cascades=k, shadow_size=size,
                  shadow_filter="hard", lam=1.0)  # fmt: skip
    density[k] = sr.cascades.texel_density(f.gbuffer, f.shadows)
    L.say(f"{k} cascade(s): median {np.nanmedian(density[k]):.2g} texels per pixel")
with np.errstate(divide="ignore"):
    logs = {f"{k} cascade(s): log10 texels / pixel": np.log10(d) for k, d in density.items()}
L.show(grid(logs, cmap="coolwarm_r", vmin=-3, vmax=1, colorbar="log10 texels per pixel"),
       "texel_density")  # fmt: skip

# %% [markdown]
# ## Step 4 — A moving camera: shimmer, and stabilisation
#
# Each frame fits its boxes anew; when the camera moves, the texel grid slides over the
# ground and shadow edges crawl (*shimmer*). `stabilize=True` fixes each box's size (the
# slice's bounding sphere) and snaps its origin to whole texels, so the grid stays put.
# `sr.motion` renders a camera path and follows the first frame's surface points; red marks
# points whose lit state changed between two frames. The full table is the motion family in
# [benchmarks/RESULTS.md](../benchmarks/RESULTS.md).

# %%
path = sr.motion.camera_path(scene.camera, "strafe", 4 if L.small else 6)
shimmer = {}
for stabilize in (False, True):
    clip = sr.motion.render_path(scene, path, L.width // 2, L.height // 2, partition="pssm",
                                 cascades=m, shadow_size=size, shadow_filter="hard", lam=1.0,
                                 stabilize=stabilize)  # fmt: skip
    shimmer[stabilize] = sr.motion.shimmer(clip)["shimmer"]
    picture = clip.images()[0].copy()
    picture[sr.motion.shimmer_map(clip)] = (1.0, 0.1, 0.1)
    name = f"stabilize={stabilize}: shimmer {100 * shimmer[stabilize]:.2f} %"
    shown[name] = picture
    L.say(name)
L.show(grid({k: v for k, v in shown.items() if k.startswith("stabilize")}), "shimmer")
