"""The shadows family: partitions x cascades x map sizes, then every filter, against three
truths: the hard sun at pixel centres (binary), averaged over each pixel's area (what an
anti-aliased image shows: the primary error), and a sun of finite size (penumbrae)."""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from softrice import reference
from softrice.shadows.pcf import Bias
from softrice.tools.tradeoff.sweep import (
    EDGE_RADIUS,
    MSM_DEPTH_BIAS,
    Sweep,
    View,
    add_times,
    make_row,
    seconds,
)

# --- shadows -------------------------------------------------------------------------------


@dataclass(frozen=True)
class ShadowFilter:
    """One lookup on a cascade set: render kwargs of the filter and a short label."""

    name: str  # "hard" | "pcf" | "vsm" | "msm" | "msm16" | "evsm2" | "evsm4"
    kernel: str = "poisson"
    radius: float = 1.5
    blur: float = 0.0
    bound: str = "hamburger"  # MSM's moment problem
    bleeding: float = 0.0  # MSM's light-bleeding reduction
    variant: str = ""  # a key of PCF_VARIANTS: biases, taps and sizes beyond the defaults

    @property
    def moments(self) -> bool:
        return self.name in ("vsm", "msm", "msm16", "evsm2", "evsm4")

    def label(self, msaa: int) -> str:
        if self.name == "pcf":
            return f"pcf {self.kernel} r{self.radius:g} {self.variant}".rstrip()
        if self.moments:
            extra = " hausdorff" if self.bound == "hausdorff" else ""
            extra += f" bleeding{self.bleeding:g}" if self.bleeding else ""
            return f"{self.name}{extra} msaa{msaa} blur{self.blur:g} {self.variant}".rstrip()
        return self.name

    def options(self, shadows) -> dict:
        """The row's render options beyond the filter and its size: MSM's bound and
        light-bleeding reduction, and the variant's on these cascades (``PCF_VARIANTS``)."""
        options = {"msm_bound": self.bound} if self.bound != "hamburger" else {}
        options |= {"msm_bleeding": self.bleeding} if self.bleeding else {}
        if not self.variant:
            return options
        texels = [c.texel_world for c in shadows.cascades if not c.skipped]
        if self.moments:  # "in metres": the blur in the finest cascade's texels
            return options | {"shadow_blur_m": round(self.blur * min(texels), 6)}
        return options | PCF_VARIANTS[self.variant](self.radius, min(texels), max(texels))


def _metres_bias(radius: float, finest: float, coarsest: float) -> dict:
    b = Bias()
    return {"bias": Bias(b.constant, round(b.slope * coarsest, 6), round(b.normal * coarsest, 6),
                         units="metres")}  # fmt: skip


_PLANE = Bias(0.0, 0.0, Bias().normal, receiver_plane=True)  # the plane and a normal offset

#: PCF variants of the filter grid (``Sweep.pcf_variants``): name -> (radius in texels, the
#: finest and the coarsest texel of the cascades in metres) -> render options; each changes
#: one thing against the row without a variant. In metres: the radius of the finest cascade,
#: the default biases of the coarsest (no cascade gets less bias than in texels).
PCF_VARIANTS: dict[str, Callable[[float, float, float], dict]] = {
    "plane": lambda r, fine, coarse: {"bias": _PLANE},
    "plane only": lambda r, fine, coarse: {"bias": Bias(0.0, 0.0, 0.0, receiver_plane=True)},
    "bilinear": lambda r, fine, coarse: {"pcf_tap": "bilinear"},
    "plane bilinear": lambda r, fine, coarse: {"pcf_tap": "bilinear", "bias": _PLANE},
    "grazing normal": lambda r, fine, coarse: {"bias": Bias(normal_grazing=True)},
    "radius in metres": lambda r, fine, coarse: {"pcf_radius_m": round(r * fine, 6)},
    "biases in metres": _metres_bias,
}  # fmt: skip


@dataclass
class ShadowGroup:
    """Settings sharing one cascade set (partition, cascades, map size, MSAA, and SDSM's
    split scheme, its balance and the texel shape)."""

    partition: str
    cascades: int
    size: int | str  # "auto": shadow_size="auto" up to size_max
    msaa: int
    filters: list[ShadowFilter]
    splits: str = "log"
    balance: str = "depth"
    texel_shape: str = "square"
    size_max: int = 2048  # shadow_size_max, when size is "auto"

    @property
    def size_label(self) -> str:
        """``1024²``, or ``auto≤2048²`` for ``shadow_size="auto"``."""
        return f"auto≤{self.size_max}²" if self.size == "auto" else f"{self.size}²"

    @property
    def options(self) -> dict:
        """The cascade options that differ from render's defaults (render kwargs)."""
        out = {} if self.splits == "log" else {"splits": self.splits}
        if self.splits == "adaptive" and self.balance != "depth":
            out["balance"] = self.balance
        if self.texel_shape != "square":
            out["texel_shape"] = self.texel_shape
        return out

    @property
    def scheme(self) -> str:
        """The partition and its non-default options: "sdsm kmeans rectangular"."""
        return " ".join([self.partition, *self.options.values()])


def shadow_groups(sweep: Sweep) -> list[ShadowGroup]:
    """The partition grid (hard comparisons), then the filter grid at one setting."""
    plain = ("log", "depth", "square")
    groups = {
        (p, c, s, 1, *plain): ShadowGroup(p, c, s, 1, [ShadowFilter("hard")])
        for p in sweep.partitions
        for c in sweep.cascades
        for s in sweep.map_sizes
    }
    fc, fs = sweep.filter_cascades, sweep.filter_size
    for scheme in sweep.sdsm_schemes:  # split schemes and texel shapes, hard lookups
        group = ShadowGroup("sdsm", fc, fs, 1, [ShadowFilter("hard")], *scheme)
        groups.setdefault(("sdsm", fc, fs, 1, *scheme), group)
    for cap in sweep.auto_caps:  # the smallest maps the frame needs, hard lookups
        hard = [ShadowFilter("hard")]
        groups[("sdsm", fc, "auto", cap)] = ShadowGroup("sdsm", fc, "auto", 1, hard, size_max=cap)
    for msaa in sweep.msaa:
        key = ("sdsm", fc, fs, msaa, *plain)
        group = groups.setdefault(key, ShadowGroup("sdsm", fc, fs, msaa, []))
        if msaa == 1:
            if not any(f.name == "hard" for f in group.filters):
                group.filters.append(ShadowFilter("hard"))
            group.filters += [ShadowFilter("pcf", k, r) for k, r in sweep.pcf]
            group.filters += [ShadowFilter("pcf", "poisson", 1.5, variant=v)
                              for v in sweep.pcf_variants]  # fmt: skip
        group.filters += [
            ShadowFilter(m, blur=b) for m in sweep.moment_filters for b in sweep.blurs
        ]
        group.filters += [
            ShadowFilter("msm", blur=b, bound=bound, bleeding=bleeding)
            for bound, bleeding in sweep.msm_variants
            for b in sweep.blurs
        ]
        if msaa == 1 and sweep.blur_in_metres:  # sigma 1 texel of the finest cascade
            group.filters += [ShadowFilter(m, blur=1.0, variant="in metres")
                              for m in sweep.moment_filters]  # fmt: skip
    return list(groups.values())


def _lookup(view: View, shadows, f: ShadowFilter) -> tuple[np.ndarray, float, float]:
    """Visibility of one filter on a built cascade set: (visibility, filter s, lookup s)."""
    from softrice.shadows.cascades import cascade_visibility
    from softrice.shadows.filterable import moment_visibility, render_moment_maps

    light = view.scene.light.direction
    t_filter = 0.0
    if f.moments:
        metres = f.options(shadows).get("shadow_blur_m")
        sigma = f.blur if metres is None else shadows.texels(metres)
        t_filter = seconds(lambda: render_moment_maps(shadows, f.name, sigma))
        t = time.perf_counter()
        vis = moment_visibility(view.gbuffer, shadows, light, f.name, depth_bias=MSM_DEPTH_BIAS,
                                msm_bound=f.bound, msm_bleeding=f.bleeding)  # fmt: skip
    else:
        o = f.options(shadows)
        t = time.perf_counter()
        vis = cascade_visibility(
            view.gbuffer, shadows, light, "hard" if f.name == "hard" else "pcf",
            kernel=f.kernel, radius=f.radius, taps=16, seed=0, bias=o.get("bias"),
            tap=o.get("pcf_tap", "point"), radius_m=o.get("pcf_radius_m"),
        )  # fmt: skip
    return vis, t_filter, time.perf_counter() - t


def _run_group(view: View, g: ShadowGroup):
    """Build the group's cascades once, then every filter: (shadows, [(vis, stages)])."""
    from softrice.shadows.cascades import build_cascades

    shadows = build_cascades(
        view.scene, view.gbuffer, view.aspect, g.partition, g.cascades, g.size, samples=g.msaa,
        splits=g.splits, balance=g.balance, texel_shape=g.texel_shape, shadow_size_max=g.size_max,
    )  # fmt: skip
    shared = {k: shadows.timings.get(k, 0.0) for k in ("fit", "reduce", "shadow_maps")}
    out = []
    for f in g.filters:
        vis, t_filter, t_lookup = _lookup(view, shadows, f)
        out.append((vis, {**shared, "filter": t_filter, "lookup": t_lookup}))
    return shadows, out


def shadow_errors(
    visibility: np.ndarray,
    truth: np.ndarray,
    facing: np.ndarray | None = None,
    area: np.ndarray | None = None,
    soft: np.ndarray | None = None,
) -> dict[str, float]:
    """A technique's errors against each shadow truth, on the pixels that face the light.

    Against the ray-traced truth at pixel centres (binary): disagreement, false shadow, light
    leak (away from true edges) and mean abs error. Against the pixel-area truth (``area``,
    the hard sun averaged over each pixel: what an anti-aliased image should show): RMSE and
    mean abs error. Against the soft truth (``soft``, a sun of finite size): RMSE. Pixels
    that face away from the light are 0 in every technique and truth, so they are left out
    (``facing``); ``disagree_all`` keeps them, as the metric did before.
    """
    counted = np.isfinite(truth) if facing is None else np.isfinite(truth) & facing
    v, t = visibility[counted].astype(np.float64), truth[counted].astype(np.float64)
    errors = {
        "disagree": reference.visibility_disagreement(visibility, truth, mask=facing),
        "disagree_all": reference.visibility_disagreement(visibility, truth),
        "false_shadow": float(np.mean((v < 0.5) & (t >= 0.5))) if v.size else math.nan,
        "leak": reference.light_leak(visibility, truth, edge_radius=EDGE_RADIUS, mask=facing),
        "abs_err": float(np.mean(np.abs(v - t))) if v.size else math.nan,
    }
    if area is not None:
        errors["area_rmse"] = reference.visibility_rmse(visibility, area, mask=facing)
        errors["area_mae"] = reference.visibility_mae(visibility, area, mask=facing)
    if soft is not None:
        errors["soft_rmse"] = reference.visibility_rmse(visibility, soft, mask=facing)
    return errors


def view_errors(visibility: np.ndarray, view: View) -> dict[str, float]:
    """:func:`shadow_errors` against every truth the view holds."""
    return shadow_errors(visibility, view.truth, view.facing, view.area_truth, view.soft_truth)


def density_of(gbuffer, shadows) -> dict[str, float]:
    """Median shadow-map texels per pixel and the share of undersampled pixels (< 1)."""
    from softrice.shadows.cascades import texel_density

    if shadows is None or not shadows.cascades:
        return {"texels_per_px": math.nan, "undersampled": math.nan}
    d = texel_density(gbuffer, shadows)
    d = d[np.isfinite(d)]
    if not d.size:
        return {"texels_per_px": math.nan, "undersampled": math.nan}
    return {"texels_per_px": float(np.median(d)), "undersampled": float(np.mean(d < 1.0))}


def fill_of(gbuffer, shadows) -> dict[str, float]:
    """Mean over the cascades of the share of each map its samples' box covers."""
    from softrice.shadows.cascades import fill_fraction

    if shadows is None or not shadows.cascades:
        return {"fill": math.nan}
    fill = fill_fraction(gbuffer, shadows)
    return {"fill": float(np.nanmean(fill)) if np.isfinite(fill).any() else math.nan}


def shadows_family(view: View, sweep: Sweep, progress) -> list[dict]:
    """Rows of every shadow setting, and the ray-traced reference itself."""
    groups = shadow_groups(sweep)
    rows = []
    for i, g in enumerate(groups):
        shadows, results = _run_group(view, g)  # warm-up: its output gives the errors
        density = {**density_of(view.gbuffer, shadows), **fill_of(view.gbuffer, shadows)}
        for f, (vis, _) in zip(g.filters, results, strict=True):
            label = f"{g.scheme} {g.cascades}x{g.size_label} {f.label(g.msaa)}"
            params = {"partition": g.partition, "cascades": g.cascades, "shadow_size": g.size,
                      "shadow_filter": f.name, "shadow_msaa": g.msaa, **g.options}  # fmt: skip
            if g.size == "auto":
                params["shadow_size_max"] = g.size_max
            render = True  # a preset cannot set bias: rows with one are not offered
            if f.name == "pcf":
                params.update(pcf_kernel=f.kernel, pcf_radius=f.radius)
                options = f.options(shadows)
                params.update({k: v for k, v in options.items() if k != "bias"})
                if "bias" in options:
                    params["bias"] = dataclasses.asdict(options["bias"])
                    render = False
            if f.moments:
                params["shadow_blur"] = f.blur
                params.update(f.options(shadows))
            errors = {**view_errors(vis, view), **density}
            render = None if render is False else dict(params)
            rows.append(make_row("shadows", label, params, errors, render=render))
        progress(
            "shadows", i + 1, len(groups) + sweep.reps, f"warm-up {g.partition} {g.size_label}"
        )

    def group_task(g: ShadowGroup) -> Callable[[], dict]:
        return lambda: {j: st for j, (_, st) in enumerate(_run_group(view, g)[1])}

    def truth_task() -> dict:
        return {0: {"trace": seconds(lambda: _truth(view))}}

    tasks = [group_task(g) for g in groups] + [truth_task]
    per_task: list[list[dict]] = [[] for _ in tasks]
    for rep in range(sweep.reps):
        for task, out in zip(tasks, per_task, strict=True):
            out.append(task())
        progress("shadows", len(groups) + rep + 1, len(groups) + sweep.reps, f"round {rep + 1}")
    index = 0
    for i, g in enumerate(groups):
        for j in range(len(g.filters)):
            stages = {k: [call[j][k] for call in per_task[i]] for k in per_task[i][0][j]}
            totals = [sum(call[j].values()) for call in per_task[i]]
            add_times(rows[index], totals, stages)
            index += 1
    again = _truth(view)  # a second, separate ray cast
    ref = make_row("shadows", "ray traced (reference)", {"backend": reference.backend()},
                   view_errors(again, view), reference=True)  # fmt: skip
    add_times(ref, [call[0]["trace"] for call in per_task[-1]])
    rows.append(ref)
    return rows


def _truth(view: View) -> np.ndarray:
    return reference.ray_traced_visibility(view.scene, view.gbuffer)
