"""The lessons run, write every step's image, do not block, fit their budget, and show what
they claim.

Every ``lessons/NN_*.py`` is found by glob. A notebook lesson (a jupytext "percent" script)
is run once at its small size (``--small --no-pause``) into a temporary folder; its module
globals are kept, so the tests below can check a lesson's headline number against what
softrice returns.
"""

from __future__ import annotations

import functools
import io
import re
import runpy
import sys
import tempfile
from pathlib import Path

import imageio.v3 as iio
import jupytext
import numpy as np
import pytest

import softrice as sr
from softrice import transforms
from softrice.shadows import evsm

LESSONS = Path(__file__).resolve().parent.parent / "lessons"
LESSON_FILES = sorted(LESSONS.glob("[0-9][0-9]_*.py"))
NOTEBOOKS = [p for p in LESSON_FILES if p.read_text(encoding="utf-8").startswith("# %%")]
MAX_LINES, STEPS = 250, range(3, 7)
sys.path.insert(0, str(LESSONS))

import _runtime  # noqa: E402  (lessons/ is not a package)


@functools.cache
def notebook(stem: str) -> dict:
    """The globals of lesson ``stem`` after a run at its small size (images in a temp dir)."""
    out = Path(tempfile.mkdtemp(prefix=f"lesson-{stem}-"))
    saved, sys.argv = sys.argv, [stem, "--small", "--no-pause", "--out", str(out)]
    saved_stdin, sys.stdin = sys.stdin, io.StringIO("")
    try:
        return runpy.run_path(str(LESSONS / f"{stem}.py"), run_name="__main__")
    finally:
        sys.argv, sys.stdin = saved, saved_stdin


class FakeTTY(io.StringIO):
    def isatty(self) -> bool:
        return True


def no_input(*args):
    raise AssertionError("the lesson waited for Enter")


@pytest.fixture
def no_tty(monkeypatch):
    """Standard input is a pipe (not a terminal) and input() must not be called."""
    monkeypatch.setattr(sys, "stdin", io.StringIO(""))
    monkeypatch.setattr("builtins.input", no_input)


def test_lessons_are_found_and_every_one_is_a_notebook():
    stems = [p.stem for p in LESSON_FILES]
    assert "01_triangles" in stems and "16_deferred" in stems
    assert NOTEBOOKS == LESSON_FILES


# ---------------------------------------------------------------------------------------------
# every notebook lesson: its shape, its run, its key image


def shows(path: Path) -> list[str]:
    """The ``L.show(...)`` calls of a lesson: one per step."""
    return re.findall(r"^L\.show\(.*", path.read_text(encoding="utf-8"), flags=re.M)


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_notebook_lesson_has_the_shape_of_a_lesson(path):
    text = path.read_text(encoding="utf-8")
    n_lines = len(text.splitlines())
    assert n_lines <= MAX_LINES, f"{path.stem}: {n_lines} lines > {MAX_LINES}"
    nb = jupytext.read(path, fmt="py:percent")
    kinds = [c.cell_type for c in nb.cells]
    assert kinds[0] == "markdown" and "code" in kinds
    assert nb.cells[0].source.startswith(f"# Lesson {path.stem[:2]} ")
    assert f'L = start("{path.stem}"' in text  # the runtime finds the file by its name
    steps = shows(path)
    assert len(steps) in STEPS, f"{path.stem}: {len(steps)} steps, expected 3-6"
    headings = re.findall(r"^# ## Step (\d+) ", text, flags=re.M)
    assert headings == [str(k) for k in range(1, len(steps) + 1)]
    assert text.count("key=True") == 1, "exactly one key image"
    assert not re.search(r"_lesson\b|\bload\(|run_path|import_module|\d\d_\w+\.py\b", text), (
        "a lesson must not import another lesson"
    )


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_notebook_lesson_runs_small_and_writes_one_image_per_step(path, no_tty):
    g = notebook(path.stem)
    run = g["L"]
    assert run.steps == len(shows(path)) and len(run.written) == run.steps
    for k, png in enumerate(run.written, start=1):
        assert png.name.startswith(f"step{k:02d}_")
        image = iio.imread(png)
        assert image.ndim == 3 and min(image.shape[:2]) >= 8
        assert image.std() > 0, f"{png.name} is a flat colour"


def test_every_lesson_has_a_committed_key_image_shown_in_the_readme():
    text = (LESSONS / "README.md").read_text(encoding="utf-8")
    total = 0
    for path in NOTEBOOKS:
        key = LESSONS / "images" / f"{path.stem}.png"
        assert key.is_file(), f"{key} is not committed (run the lesson with --key-images)"
        assert iio.imread(key).ndim == 3
        assert f"(images/{path.stem}.png)" in text, f"lessons/README.md does not show {key.name}"
        total += key.stat().st_size
    assert total < 8_000_000  # small PNGs, a few MB in all
    for link in re.findall(r"\((images/[\w.-]+\.png)\)", text):
        assert (LESSONS / link).is_file(), link


def test_walk_through_pauses_only_at_a_terminal(monkeypatch, tmp_path):
    path = NOTEBOOKS[0]
    calls = []
    monkeypatch.setattr("builtins.input", lambda *a: calls.append(a) or "")
    monkeypatch.setattr(sys, "stdin", io.StringIO(""))
    run = _runtime.start(path.stem, argv=["--small", "--out", str(tmp_path)])
    assert run.pause() is False
    monkeypatch.setattr(sys, "stdin", FakeTTY(""))
    assert _runtime.start(path.stem, argv=["--no-pause"]).pause() is False
    assert run.pause() is True and len(calls) == 1
    assert run.small and run.width < _runtime.start(path.stem, argv=[]).width
    assert run.path == path
    assert run.out == tmp_path / path.stem  # --out DIR keeps the lesson's own subfolder


# ---------------------------------------------------------------------------------------------
# lesson 01


def test_01_hand_coverage_is_softrices_and_the_top_left_rule_covers_once():
    g = notebook("01_triangles")
    np.testing.assert_array_equal(g["inside_by_hand"], g["library"] == 1)
    n = g["n"]
    assert g["top_left"].max() == 1 and g["top_left"].sum() == n * n
    assert (g["naive"] == 2).sum() == n + 1  # every centre on the shared diagonal
    for by_hand, samples in zip(g["msaa_by_hand"], g["msaa"], strict=True):  # MSAA's 4 samples
        np.testing.assert_array_equal(by_hand, samples == 1)
    share = g["share"]
    assert np.all(share[g["inside_by_hand"]] > 0) and ((share > 0) & (share < 1)).any()
    # step 3: each shift of a tenth of a pixel changes which centres the sliver covers
    covers = g["covers"]
    assert len(covers) >= 3 and all(
        (a != b).any() for a, b in zip(covers[:-1], covers[1:], strict=True)
    )
    assert (g["snapped"] * 256).is_integer() and abs(g["snapped"] - g["y"]) <= 1 / 512


def test_01_window_to_clip_is_the_inverse_viewport():
    xy = np.array([[0.0, 0.0], [7.0, 5.0], [3.5, 2.5]])
    clip = transforms.window_to_clip(xy, 7, 5)
    back = np.stack([(clip[:, 0] + 1) * 7 / 2, (1 - clip[:, 1]) * 5 / 2], axis=1)
    np.testing.assert_allclose(back, xy)
    with pytest.raises(ValueError, match="xy"):
        transforms.window_to_clip([1.0, 2.0], 7, 5)


def test_01_the_z_buffer_keeps_the_nearer_triangle_on_each_side():
    g = notebook("01_triangles")
    tri, w = g["r"].triangle, g["W"]
    row = tri[g["H"] // 2]
    assert row[1] == 0 and row[w - 2] == 1  # each triangle wins where it is nearer


# ---------------------------------------------------------------------------------------------
# lesson 02


def test_02_hand_interpolation_is_the_gbuffer_and_screen_space_is_wrong():
    g = notebook("02_visibility_buffer")
    m = g["g"].mask
    assert m.sum() > 100
    np.testing.assert_allclose(g["right"][m], g["g"].position[m], atol=2e-3)
    floor = m & (g["g"].normal[..., 1] > 0.99)
    assert np.nanmax(np.abs(g["wrong"][floor] - g["g"].position[floor])) > 0.05


# ---------------------------------------------------------------------------------------------
# lesson 03


def test_03_hand_comparison_is_softrices_and_the_default_bias_removes_acne():
    g = notebook("03_shadow_map")
    m = g["g"].mask
    np.testing.assert_array_equal(g["by_hand"][m], g["library"][m])
    assert g["wrong"] < 0.05
    no_bias = sr.render(g["grazing"], 96, 54, cascades=1, shadow_size=32, shadow_filter="hard",
                        bias=sr.pcf.Bias(0.0, 0.0, 0.0))  # fmt: skip
    default = sr.render(g["grazing"], 96, 54, cascades=1, shadow_size=32, shadow_filter="hard")
    truth = sr.reference.ray_traced_visibility(g["grazing"], default.gbuffer)
    acne = sr.reference.visibility_disagreement(no_bias.visibility, truth)
    assert acne > 0.2 and sr.reference.visibility_disagreement(default.visibility, truth) < 0.05
    wrong, leak = zip(*g["scores"].values(), strict=True)  # default, plane, bilinear, metres
    assert leak[1] < leak[0] / 2 and leak[2] <= leak[1] + 0.01  # the receiver plane leaks less


# ---------------------------------------------------------------------------------------------
# lesson 04


def test_04_the_slides_two_rotations_are_light_basis_and_the_naive_rule_flips():
    g = notebook("04_light_space")
    np.testing.assert_allclose(g["R"], g["library"], atol=1e-12)
    r, sun, forward = g["R"], g["sun"], g["camera"].forward
    np.testing.assert_allclose(r @ sun / np.linalg.norm(sun), [0, 0, -1], atol=1e-12)
    f = r @ forward
    assert abs(f[1]) < 1e-12 and f[0] > 0  # the view runs to the right
    seed_steps = np.degrees(
        np.arccos(np.clip(np.sum(g["seed_x"][1:] * g["seed_x"][:-1], 1), -1, 1))
    )
    naive = g["series"]["naive: projected forward"]
    assert seed_steps.max() < 5.0 and np.abs(np.diff(naive)).max() > 170.0


# ---------------------------------------------------------------------------------------------
# lesson 05


def test_05_hand_splits_are_softrices_and_stabilize_stops_the_shimmer():
    from softrice import splits

    g = notebook("05_pssm")
    for lam, ours in g["by_hand"].items():
        np.testing.assert_allclose(ours, splits.practical_splits(g["near"], g["far"], 4, lam))
    np.testing.assert_allclose(g["by_hand"][0.0], splits.uniform_splits(g["near"], g["far"], 4))
    np.testing.assert_allclose(g["by_hand"][1.0], splits.log_splits(g["near"], g["far"], 4))
    d = g["density"]
    assert np.nanmedian(d[4]) > 5 * np.nanmedian(d[1])  # more cascades, more texels per pixel
    assert g["shimmer"][False] > 0 and g["shimmer"][True] == 0.0


# ---------------------------------------------------------------------------------------------
# lesson 06


def test_06_hand_level_one_and_boxes_are_softrices_and_sdsm_beats_pssm():
    from softrice.shadows import splits

    g = notebook("06_sdsm_reduction")
    lib = g["levels"][1].min
    h, w = g["level1"].shape
    np.testing.assert_array_equal(g["level1"], lib[:h, :w])
    d = g["depth"]
    assert g["z_min"] == np.nanmin(d) and g["z_max"] == np.nanmax(d)  # the top level
    pts, part, lo, hi = g["points"], g["part"], g["lo"], g["hi"]
    for k in range(g["m"]):
        mine = pts[part == k]
        if len(mine):
            np.testing.assert_allclose(lo[k], mine.min(0))
            np.testing.assert_allclose(hi[k], mine.max(0))
    medians = [float(k.split("median ")[1].split(" ")[0]) for k in g["shown"]]
    assert medians[1] > 5 * medians[0]  # SDSM gives many more texels per pixel than PSSM
    x, cost = np.log(g["z"]), g["cost"]  # the k-means objective: within-cluster squares
    for name, s in g["schemes"].items():
        part = splits.partition_index(g["z"], s)
        assert part.min() == 0  # every sample in a cascade
        mine = sum(x[part == k].var() * (part == k).sum() for k in np.unique(part))
        assert abs(cost[name] - mine) < 1e-6 * mine
    assert cost["kmeans"] < 0.75 * cost["log"] and cost["kmeans"] <= cost["adaptive"]


# ---------------------------------------------------------------------------------------------
# lesson 07


def test_07_sdsm_boxes_hold_their_samples_and_are_smaller_than_pssms():
    from softrice.shadows.lightspace import to_light_space

    g = notebook("07_sdsm_tight_frusta")
    f = g["frames"]["sdsm"]
    p = to_light_space(f.gbuffer.position, f.shadows.light_view)
    for c in f.shadows.cascades:
        mine = p[f.cascade == c.index]
        if len(mine) and not c.skipped:
            assert np.all(mine[:, :2] >= c.lo[:2] - 1e-6) and np.all(mine[:, :2] <= c.hi[:2] + 1e-6)
    ratio = g["ratio"][np.isfinite(g["ratio"])]
    assert len(ratio) and np.all(ratio < 1.0)
    kept = g["series"]
    assert sum(kept["SDSM"]) < sum(kept["PSSM"])
    square, rectangular = g["fill"]["sdsm"], g["fill"]["sdsm, rectangular"]
    assert np.all(rectangular > 0.85) and np.all(rectangular > square)  # the box fills the map


# ---------------------------------------------------------------------------------------------
# lesson 08


def test_08_hand_shear_is_shear_matrix_and_flattens_the_floor():
    g = notebook("08_sheared_sdsm")
    np.testing.assert_allclose(g["library"][2, :2], g["s"], rtol=1e-12)
    R, s = g["R"], g["s"]
    floor = np.array([[1.0, 0.0, 2.0], [-3.0, 0.0, 0.5], [7.0, 0.0, -40.0]])  # y = 0
    p = floor @ R.T
    z = p[:, 2] + p[:, :2] @ s
    np.testing.assert_allclose(z, z[0], atol=1e-9)
    e = np.arcsin(-g["sun"][1] / np.linalg.norm(g["sun"]))
    q = np.array([0.0, 2.0, 0.0]) @ R.T  # 2 m above the floor: z' = h / sin(e)
    assert abs(q[2] + q[:2] @ s - z[0] - 2.0 / np.sin(e)) < 1e-9
    ranges = g["series"]
    assert ranges["sheared-sdsm"][-1] < ranges["sdsm"][-1] / 3


# ---------------------------------------------------------------------------------------------
# lesson 09


def test_09_hand_bound_is_vsm_chebyshev_bounds_the_truth_and_light_leaks():
    g = notebook("09_vsm")
    np.testing.assert_array_equal(g["blurred"], g["c"].moments)
    np.testing.assert_allclose(g["by_hand"], g["library"], rtol=1e-9, atol=1e-12)
    assert np.all(g["library"] >= g["truth_curve"] - 1e-9)  # an upper bound
    assert abs(g["weights"].sum() - 1) < 1e-9
    np.testing.assert_allclose(g["weights"] @ g["depths"], g["mu"][g["i"], g["j"]], atol=1e-6)
    assert abs(g["truth_curve"][-1]) < 1e-12 and g["library"][-1] > 0.2  # behind both: leaks
    # step 3: the leak counted on the ground under the slab only (the two occluders overlap),
    # recounted here from the positions
    x, y, z = np.moveaxis(g["frame"].gbuffer.position, -1, 0)
    c = g["c"]
    reach = 0.6 + 3 * g["blur"] * (c.hi[0] - c.lo[0]) / c.size
    under = (y < 0.3) & (np.abs(x) < reach) & (np.abs(z) < reach) & (g["truth"] == 0)
    np.testing.assert_array_equal(under, g["deep"])
    assert g["leak"] == (g["frame"].visibility[under] >= 0.02).mean() > 0.3
    two, far = g["at_receiver"].values()  # EVSM's two texels, by the formulas
    mean, var = 0.45, 0.5 * (0.3**2 + 0.6**2) - 0.45**2
    assert abs(two["VSM"] - var / (var + (0.62 - mean) ** 2)) < 1e-12
    b = np.array([0.5, 0.5]) @ evsm.moments(np.array([0.3, 0.6]), dtype=np.float64)
    assert two["EVSM2"] == float(evsm.evsm_visibility(b[:2], 0.62, min_variance=0.0)) < 0.05
    assert far["EVSM2"] == 1.0 and far["EVSM4"] < 0.05  # the negative warp catches the far 1 %


# ---------------------------------------------------------------------------------------------
# lesson 10


def test_10_hand_solves_are_hamburger_and_msm_leaks_less_than_vsm():
    from softrice import msm

    g = notebook("10_msm")
    assert abs(g["by_hand"] - g["library"]) < 1e-7
    b = msm.bias_moments(g["b"][g["i"], g["j"]], g["alpha"], dtype=np.float64)
    powers = np.vander(g["support"], 5, increasing=True)  # 1, z, ..., z^4
    np.testing.assert_allclose(g["w"] @ powers, [1, *b], atol=1e-7)  # it has the moments
    rng = np.random.default_rng(3)  # and on random texels, the solves are the library's
    for _ in range(20):
        d, w = np.sort(rng.uniform(0, 1, 4)), rng.dirichlet(np.ones(4))
        m = (w[:, None] * msm.moments(d, np.float64)).sum(0)
        assert 0 <= msm.hamburger(m, 0.5, 1e-6, dtype=np.float64) <= 1
    leaks = {
        k.split(":")[0]: float(k.split(": ")[1].split(" %")[0]) for k in g["shown"] if ":" in k
    }
    assert leaks["MSM"] < leaks["VSM"]
    bar = g["leaks"]  # the sushi bar, every filterable map
    assert bar["msm"] < bar["vsm"] and bar["evsm4"] < bar["evsm2"]
    assert bar["msm, bleeding 0.2"] <= bar["msm"]


# ---------------------------------------------------------------------------------------------
# lesson 11


def test_11_the_msaa_resolve_is_the_mean_of_the_samples_moments_and_blur_softens():
    g = notebook("11_msm_filtering")
    np.testing.assert_allclose(g["by_hand"], g["c"].moments, atol=1e-6)
    assert g["c"].depth.shape[0] == 8  # the last render: 8 samples per texel
    soft = [float(k.split(": ")[1].split(" %")[0]) for k in g["shown"]]
    assert min(soft[1:]) > soft[0]  # any blur gives a softer edge than none
    plain, blended, band = g["seams"][0.0].visibility, g["seams"][0.2].visibility, g["band"]
    m = g["seams"][0.0].gbuffer.mask
    before = m & ~band & (g["k"] == 0)  # cascade 0 before its band: the same lookup
    np.testing.assert_array_equal(blended[before], plain[before])
    assert band.any() and np.any(blended[band] != plain[band])


# ---------------------------------------------------------------------------------------------
# lesson 12


def test_12_quantize_by_hand_is_msm_quantize_and_3e5_is_what_16_bits_need():
    g = notebook("12_precision")
    assert g["float32_error"](0.5, 1e-4, 3e-6) < 1e-2  # the bias keeps the solve well-posed
    assert g["float32_error"](0.98, 1e-4, 3e-6) > 0.2  # near 1, float32 storage breaks
    np.testing.assert_array_equal(g["by_hand"], sr.msm.quantize(g["b"]))
    broken = dict(zip(g["alphas"], g["broken"], strict=True))
    assert broken[0.0] > 0.2 and broken[3e-5] < 0.02
    assert 1e-7 < np.abs(g["bq"] - g["b"]).max() < 2e-5
    wrong = [float(k.split(": ")[1].split(" %")[0]) for k in g["shown"] if ":" in k]
    assert wrong[2] > 5 * max(wrong[0], wrong[1], 0.01)  # msm16 with float32's alpha breaks


# ---------------------------------------------------------------------------------------------
# lesson 13


def test_13_hand_pixel_is_line_sampling_and_the_error_falls_like_one_over_sqrt_n():
    g = notebook("13_line_sampling")
    assert abs(g["by_hand"] - g["library"]) < 1e-6
    rmse = dict(zip(g["counts"], g["rmse"], strict=True))
    assert rmse[1000] < rmse[100] < rmse[10] < rmse[1]
    assert 0.03 < rmse[1000] / rmse[10] < 0.3  # 1 / sqrt(100) = 0.1
    e = g["blur_rmse"]  # the bilateral blur of 16 samples, against the exact integral
    assert e["bilateral, 2 px"] < e["plain Gaussian, 2 px"] < e["16 samples"]
    from softrice.obscurance import line_sampling as ls

    sixteen = ls.line_sampling(g["depth"], g["R"], g["fov"], samples=16)
    np.testing.assert_array_equal(g["noisy"], sixteen)


# ---------------------------------------------------------------------------------------------
# lesson 14


def test_14_hand_v_c_is_area_sampling_and_it_is_near_the_exact_integral():
    from softrice.obscurance import area_sampling as asm

    g = notebook("14_area_sampling")
    assert abs(g["by_hand"] - g["library"]) < 1e-6  # the library returns float32
    d, mu, h, R = g["d"], g["mu"], g["h"], g["R"]
    assert abs(float(asm.uniform_ramp_mean(d, R, mu - h, mu + h)) - g["by_hand"]) < 1e-9
    z = np.linspace(mu - h, mu + h, 200001)  # and by brute force over Z uniform on [lo, hi]
    assert abs(np.mean(np.clip((d - z) / (2 * R) + 0.5, 0, 1)) - g["by_hand"]) < 1e-4
    err = np.sqrt(np.nanmean((g["area"] - g["exact"]) ** 2))
    assert err < 0.1


# ---------------------------------------------------------------------------------------------
# lesson 15


def test_15_hand_obscurance_is_mbvo_and_the_three_points_have_the_moments():
    from softrice import msm

    g = notebook("15_mbvo")
    assert abs(g["by_hand"] - g["library"]) < 1e-6
    t, i, j = g["t"], g["i"], g["j"]
    u = t["warp"].to_u(t["z"][i, j])
    b = msm.bias_moments(t["b"][i, j], 3e-5, dtype=np.float64)
    powers = np.vander(u, 5, increasing=True)[:, 1:]  # u, ..., u^4
    np.testing.assert_allclose(t["w"][i, j] @ powers, b, atol=1e-4)
    assert abs(t["w"][i, j].sum() - 1) < 1e-9
    rmse = {
        k: np.sqrt(np.nanmean((o - g["exact"]) ** 2))
        for k, o in (("m", g["ours"]), ("a", g["area"]))
    }
    assert rmse["m"] < 0.1 and rmse["a"] < 0.1


# ---------------------------------------------------------------------------------------------
# lesson 16


def test_16_formula_is_the_renderers_terms_switch_off_and_obscurance_matters_in_shadow():
    g = notebook("16_deferred")
    m, frame = g["m"], g["frame"]
    assert abs(g["by_hand"][m] - frame.image[m]).max() < 1e-6
    s = g["shaded"]
    both, shadows, obsc, neither = (s[k][m] for k in s)
    np.testing.assert_allclose(both, frame.image[m], atol=1e-6)
    for brighter, darker in ((shadows, both), (obsc, both), (neither, shadows), (neither, obsc)):
        assert np.all(brighter >= darker - 1e-7) and np.any(brighter > darker)
    lum, shadowed, lit = g["luminance"], g["shadowed"], g["lit"]
    loss = {k: 1 - lum["shadows + obscurance"][w].mean() / lum["shadows only"][w].mean()
            for k, w in (("shadow", shadowed), ("sun", lit))}  # fmt: skip
    assert loss["shadow"] > 2 * loss["sun"] > 0
    np.testing.assert_allclose(g["o_half"], frame.obscurance, atol=1e-6)  # the render's remap
    assert abs(np.nanmedian(g["o_sphere"][m]) - 0.5) < 0.05 and np.nanmedian(g["o_half"][m]) == 0
    assert g["ratio"]["half ball (default)"] > g["ratio"]["sphere (talk)"]
    assert 0 < g["edge"].mean() < 0.5  # MSAA: only edge pixels see a second triangle
    inner = ~g["edge"] & m
    np.testing.assert_array_equal(g["resolved"].image[inner], g["aliased"].image[inner])
