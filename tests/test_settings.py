"""The table of render options (softrice.settings) and the boundary checks (softrice.validation).

The checks are tested against the bounds written out by hand (the exact boundary, one float
step past it, the wrong types), not against values the code computes.
"""

from __future__ import annotations

import dataclasses
import doctest
import inspect
import math

import numpy as np
import pytest

import softrice as sr
from softrice import settings, validation
from softrice.settings import OPTIONS, PRESETS, TABLE
from softrice.shadows.pcf import Bias

# ---------------------------------------------------------------------------------------------
# validation


def test_number_bounds_are_closed_unless_open():
    assert validation.number(0.5, "blend", 0, 0.5) == 0.5
    assert validation.number(0, "blend", 0, 0.5) == 0.0
    with pytest.raises(ValueError, match=r"^blend must be a number from 0 to 0.5, got "):
        validation.number(math.nextafter(0.5, 1), "blend", 0, 0.5)
    with pytest.raises(ValueError, match=r"^radius must be a number > 0 \(metres\), got 0$"):
        validation.number(0, "radius", 0, lo_open=True, unit="metres")
    assert validation.number(5e-324, "radius", 0, lo_open=True) == 5e-324
    with pytest.raises(ValueError, match=r"fov_y must be a number in \(0, 180\), got 180"):
        validation.number(180, "fov_y", 0, 180, lo_open=True, hi_open=True)


@pytest.mark.parametrize("bad", [True, "1", None, float("nan"), float("inf"), [1.0], 1j])
def test_number_rejects_what_is_not_a_finite_real(bad):
    with pytest.raises(ValueError, match="^x must be a number"):
        validation.number(bad, "x")


def test_number_accepts_numpy_scalars():
    assert validation.number(np.float32(0.25), "a") == 0.25
    assert type(validation.number(np.int64(3), "a")) is float


def test_integer_takes_whole_numbers_only():
    assert validation.integer(np.int64(8), "cascades", 1, 8) == 8
    assert type(validation.integer(np.int32(3), "n")) is int
    for bad in (True, 2.0, "2", None, 9, 0):
        with pytest.raises(ValueError, match=r"^cascades must be a whole number from 1 to 8"):
            validation.integer(bad, "cascades", 1, 8)


def test_choice_lists_what_is_valid_and_keeps_bools_apart():
    assert validation.choice(None, "obscurance", (None, "ls")) is None
    assert validation.choice(np.int64(4), "samples", (1, 4)) == 4
    with pytest.raises(ValueError, match=r"^samples must be one of 1, 4, got True$"):
        validation.choice(True, "samples", (1, 4))  # True == 1, but it is a slip
    with pytest.raises(ValueError, match="one of 'ls'"):
        validation.choice(np.array(["ls"]), "obscurance", ("ls",))  # no elementwise ==


def test_boolean_vector3_and_float_dtype():
    assert validation.boolean(np.bool_(False), "stabilize") is False
    with pytest.raises(ValueError, match="stabilize must be True or False, got 1"):
        validation.boolean(1, "stabilize")
    assert validation.vector3([1, 2, 3], "eye").dtype == np.float64
    with pytest.raises(ValueError, match="eye must be 3 finite numbers"):
        validation.vector3([0, np.nan, 1], "eye")
    with pytest.raises(ValueError, match=r"depth must be float32 or float64 \(NaN where"):
        validation.float_dtype(np.zeros((3, 5), np.float16), "depth", "NaN where empty")


# ---------------------------------------------------------------------------------------------
# the table


def test_every_default_passes_its_own_row():
    for o in OPTIONS:
        assert o.check(o.default) == o.default, o.name


def test_command_line_words_round_trip():
    for o in OPTIONS:
        word = "auto" if o.default is None and o.auto else settings.spell(o.default)
        assert o.parse(word) == o.default, o.name
    assert TABLE["shadow_filter"].parse("none") is None
    assert TABLE["obscurance_radius"].parse("0.3") == 0.3
    with pytest.raises(ValueError, match=r"^cascades must be a whole number from 1 to 8"):
        TABLE["cascades"].parse("2.5")


def test_render_signature_is_the_table():
    params = inspect.signature(sr.render).parameters
    table_names = [n for n in TABLE if n not in settings.BIAS_OPTIONS]
    assert sorted(params) == sorted(["scene", *table_names, "bias", "progress",
                                     "previous_shadows"])  # fmt: skip
    for name in table_names:  # the same value, or another spelling of it (False: "none")
        assert TABLE[name].check(params[name].default) == TABLE[name].default, name
    assert params["bias"].default is None  # None: Bias(), the three rows' defaults
    assert Bias() == Bias(*(TABLE[n].default for n in settings.BIAS_OPTIONS))


def test_every_row_lands_in_the_stages_it_names_and_nowhere_else():
    held: dict[str, set[str]] = {}
    for stage, cls in settings.STAGE_SETTINGS.items():
        assert stage in settings.STAGES
        for f in dataclasses.fields(cls):
            held.setdefault(f.name, set()).add(stage)
    assert held == {o.name: set(o.stages) for o in OPTIONS}


def test_stabilize_takes_bools_names_and_objects():
    from softrice.shadows.stabilize import Stabilization

    row = TABLE["stabilize"]
    assert (row.check(False), row.check(True), row.check("snap")) == ("none", "full", "snap")
    assert row.check(np.True_) == "full"
    steps = Stabilization(snap=True)
    assert row.check(steps) is steps
    with pytest.raises(ValueError, match="stabilize must be one of 'none', 'snap'"):
        row.check(1)  # 1 == True, but not the same thing
    with pytest.raises(ValueError, match="^stabilize must be one of none, snap, quantize, full"):
        row.parse("on")  # the command line spells only the names
    assert settings.build(stabilize=steps).record()["stabilize"]["snap"] is True


def test_build_makes_frozen_stage_settings():
    s = settings.build({"cascades": 3}, shadow_filter="vsm", bias_slope=2)
    assert s.shadows.cascades == 3 and s.shadows.moments and s.moments.shadow_blur == 1.0
    assert s.shadows.bias == Bias(slope=2.0) and s.obscurance.seed == s.shadows.seed == 0
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.shadows.cascades = 5  # type: ignore[misc]
    assert settings.build(s.values()) == s


def test_check_names_the_bad_option_and_what_is_valid():
    with pytest.raises(ValueError, match=r"^unknown option 'cascade'; valid options: width, "):
        settings.check({"cascade": 2})
    with pytest.raises(ValueError, match=r"^shadow_size must be a whole number from 16 to 8192"):
        settings.check({"shadow_size": 15})
    with pytest.raises(ValueError, match=r"shadow_msaa must be 1 unless shadow_filter is"):
        settings.check({"shadow_msaa": 4, "shadow_filter": "hard"})


def test_applies_follows_the_chain():
    values = settings.defaults()
    assert not settings.applies(values, "lam")  # sdsm by default
    assert settings.applies({**values, "partition": "pssm"}, "lam")
    assert not settings.applies({**values, "partition": "pssm", "shadow_filter": None}, "lam")


def test_split_balance_and_texel_shape_rows():
    with pytest.raises(ValueError, match=r"^balance must be one of 'depth', 'samples', got"):
        settings.check({"balance": "pixels"})
    with pytest.raises(ValueError, match=r"^texel_shape must be one of 'square', 'rectangular'"):
        settings.check({"texel_shape": "oval"})
    assert settings.check({"splits": "kmeans"})["splits"] == "kmeans"
    values = {**settings.defaults(), "splits": "adaptive"}
    assert settings.applies(values, "balance")
    assert not settings.applies({**values, "splits": "kmeans"}, "balance")
    assert not settings.applies({**values, "partition": "pssm"}, "balance")  # no splits rule
    assert settings.applies({**values, "partition": "pssm"}, "texel_shape")
    assert TABLE["balance"].parse("samples") == "samples"
    assert TABLE["texel_shape"].flag == "--texel-shape"


def test_presets_are_checked_by_the_table():
    settings.check_presets(PRESETS)
    with pytest.raises(ValueError, match=r"^preset 'x': obscurance must be one of"):
        settings.check_presets({"x": {"obscurance": "ssao"}})
    with pytest.raises(ValueError, match=r"^preset 'x' must not set bias"):
        settings.check_presets({"x": {"bias_slope": 1.0}})


@pytest.mark.parametrize("module", [settings, validation])
def test_docstring_examples(module):
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0 and result.failed == 0


def test_render_docstring_example_and_parameters():
    finder = doctest.DocTestFinder()
    (test,) = finder.find(sr.pipeline.render, "render", globs={})
    runner = doctest.DocTestRunner()
    runner.run(test)
    assert runner.summarize(verbose=False).failed == 0 and test.examples
    for o in OPTIONS:  # numpydoc entries from the table
        if o.name not in settings.BIAS_OPTIONS:
            assert f"\n    {o.name} : " in sr.render.__doc__, o.name
    assert "\n    bias : pcf.Bias or None, default None" in sr.render.__doc__


def test_every_lookup_option_comes_from_a_setting_of_its_name():
    from softrice.shadows.lookup import lookup_options, shadow_lookup

    s = settings.build(shadow_filter="evsm4", pcf_radius=2.5, msm_bleeding=0.25, evsm_bleeding=0.1)
    kwargs = lookup_options(s.shadows, s.moments)
    params = inspect.signature(shadow_lookup).parameters.values()
    assert set(kwargs) == {p.name for p in params if p.kind is p.KEYWORD_ONLY}
    assert kwargs["pcf_radius"] == 2.5 and kwargs["msm_bleeding"] == 0.25
    assert kwargs["evsm_bleeding"] == 0.1 and kwargs["bias"] == s.shadows.bias
    assert kwargs["evsm_exponents"] == (s.moments.evsm_exponent, s.moments.evsm_negative_exponent)
