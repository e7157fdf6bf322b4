# %% [markdown]
# # Lesson 12 — Precision: float64, float32 and 16-bit moments
#
# The Hamburger solve (lesson 10) divides by pivots like $b_2 - b_1^2$, the variance of a
# texel's depths: close depths make it tiny, and rounding the stored moments can make it
# zero or negative. Peters & Klein (2015) bias the moments toward $(0.5, 0.5, 0.5, 0.5)$,
# $b' = (1 - \alpha) b + \alpha\,(0.5, \dots)$, with $\alpha \approx 3 \cdot 10^{-5}$ for
# 16-bit storage and $10^{-6}$-$3 \cdot 10^{-6}$ for float32. Where each precision breaks,
# on synthetic texels and in a frame; the full sweep is `softrice tradeoff`'s precision
# family ([benchmarks/RESULTS.md](../benchmarks/RESULTS.md)).

# %%
import numpy as np
from _figures import chart, grid
from _runtime import start

import softrice as sr
from softrice import reference
from softrice.shadows import msm

L = start("12_precision", width=640, height=360)
F64, F32 = np.float64, np.float32

# %% [markdown]
# ## Step 1 — float32 storage of two close depths
#
# A texel half at $c - d/2$, half at $c + d/2$; fragments around it. We store the four
# moments in float32 and compare the shadow intensity with the float64 one. Two depths
# make the Hankel matrix singular, so without a bias the answer is unreliable at almost any
# separation; with $\alpha = 3 \cdot 10^{-6}$ it holds at $c = 0.5$ down to $d = 10^{-5}$,
# but near depth 1 float32 has too few digits for $z^4$ and it breaks below
# $d \approx 5 \cdot 10^{-4}$.

# %%
separations = np.geomspace(1e-5, 1e-1, 17)


def float32_error(centre, d, alpha):
    z = np.array([centre - d / 2, centre + d / 2])
    b = msm.moments(z, F64).mean(axis=0)
    z_f = centre + np.array([-1.0, -0.25, 0.25, 1.0]) * d
    exact = msm.hamburger(b, z_f, alpha, dtype=F64)
    stored = msm.hamburger(b.astype(F32), z_f.astype(F32), alpha, dtype=F32)
    return float(np.abs(stored.astype(F64) - exact).max())


series = {f"c = {c}, alpha = {a:g}": [float32_error(c, d, a) for d in separations]
          for c in (0.5, 0.98) for a in (0.0, 3e-6)}  # fmt: skip
L.show(chart(separations, series, "separation d of the two depths",
             "|s_float32 - s_float64|", logx=True), "float32_error", key=True)  # fmt: skip

# %% [markdown]
# ## Step 2 — 16-bit storage: the optimized quantization
#
# 16 bits per moment would waste most levels on the strongly correlated $z^k$; the paper's
# affine map $b_q = b\,M + (0.0360, 0, 0, 0)$ decorrelates them into $[0, 1]$ before
# rounding to 65536 levels (`msm.quantize`, `msm.dequantize`). Its round-trip error is
# $10^{-7}$-$10^{-5}$, enough to break texels whose variance is smaller than that unless
# $\alpha$ lifts it: the share of shadow-edge texels whose receiver gets a wrong answer.

# %%
rng = np.random.default_rng(L.seed)
n = 500 if L.small else 4000
zc = rng.uniform(0.05, 0.9, n)  # a caster covering a fraction w of the texel
zr = np.minimum(zc + 10 ** rng.uniform(-3, -1, n), 0.999)  # a receiver a gap behind it
w = rng.uniform(0.05, 0.95, n)
b = w[:, None] * msm.moments(zc, F64) + (1 - w[:, None]) * msm.moments(zr, F64)
by_hand = np.rint(np.clip(b @ msm.QUANT_M + msm.QUANT_OFFSET, 0, 1) * 65535).astype(np.uint16)
bq = msm.dequantize(msm.quantize(b), F64)
L.say(f"quantize by hand = msm.quantize: {np.array_equal(by_hand, msm.quantize(b))}; "
      f"round-trip error up to {np.abs(bq - b).max():.1e}")  # fmt: skip
alphas = [0.0, 1e-6, 3e-6, 1e-5, 3e-5, 1e-4, 3e-4]
broken = []
for a in alphas:
    exact, stored = (msm.hamburger(m, zr, a, 1e-4, dtype=F64) for m in (b, bq))
    broken.append(float(np.mean(np.abs(stored - exact) > 0.1)))
    L.say(f"alpha {a:<7g}: {100 * broken[-1]:5.1f} % of receivers broken by 16 bits")
fig = chart(np.maximum(alphas, 1e-7), {"16-bit moments": broken}, "alpha (0 drawn at 1e-7)",
            "share of broken receivers", logx=True)  # fmt: skip
L.show(fig, "alpha")

# %% [markdown]
# ## Step 3 — In a frame
#
# `shadow_filter="msm"` stores float32 moments with $\alpha = 3 \cdot 10^{-6}$, `"msm16"`
# 16-bit ones with $3 \cdot 10^{-5}$. The larger bias leaks a little more light at shadow
# edges, the price of the shorter storage; `msm16` with float32's small $\alpha$ breaks.

# %%
scene = sr.builtin_scene("box-on-plane")
g = sr.render(scene, L.width, L.height, shadow_filter=None).gbuffer
truth = reference.ray_traced_visibility(scene, g)
shown = {"ray-traced truth": truth}
variants = {
    "msm (float32, 3e-6)": {"shadow_filter": "msm"},
    "msm16 (3e-5)": {"shadow_filter": "msm16"},
    "msm16 with 3e-6": {"shadow_filter": "msm16", "msm_alpha": 3e-6},
}
for name, kw in variants.items():
    f = sr.render(scene, L.width, L.height, cascades=1, shadow_size=256, **kw)
    wrong = reference.visibility_disagreement(f.visibility, truth)
    shown[f"{name}: {100 * wrong:.2f} % wrong"] = f.visibility
    L.say(f"{name:20s} disagrees with the truth on {100 * wrong:.2f} % of pixels")
L.show(grid(shown, columns=2, cmap="gray", vmin=0, vmax=1), "frames")
