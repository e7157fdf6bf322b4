"""The ``softrice`` command line: options, presets, errors, progress and the lessons.

Every frame rendered here is tiny (at most 64 x 36 pixels, 64^2 shadow maps, small scenes),
so the file runs in seconds once the Numba kernels are cached.
"""

from __future__ import annotations

import inspect
import io
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

import softrice as sr
from softrice import cli
from softrice.pipeline import PRESETS
from softrice.shadows.pcf import Bias

TINY = ["--width", "48", "--height", "27", "--shadow-size", "64"]
LESSONS = Path(__file__).resolve().parent.parent / "lessons"
LINE = re.compile(r"^\[ *\d+\.\d s\] \S")  # "[  1.3 s] shadow maps: ..."


def run_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "softrice.tools.cli", *args],
                          capture_output=True, text=True)  # fmt: skip


def error_line(err: str) -> str:
    """The stderr of a failed command must be exactly one 'softrice: error:' line."""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("softrice: error: "), err
    return lines[0]


def snapshot(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in folder.iterdir()} if folder.exists() else {}


# ---------------------------------------------------------------------------------------------
# --help and the options


def help_text(capsys, *argv: str) -> str:
    assert cli.main([*argv, "--help"]) == 0
    return capsys.readouterr().out


def test_help_explains_every_render_option(capsys):
    text = " ".join(help_text(capsys, "render").split())  # independent of the line wrapping
    # every keyword of softrice.render has its option (the Bias as its three numbers; a
    # previous frame's shadows are not a setting) ...
    params = inspect.signature(sr.render).parameters
    names = [n for n in params if n not in ("scene", "progress", "previous_shadows")]
    flags = ["--bias-constant", "--bias-slope", "--bias-normal"]
    flags += ["--" + n.replace("_", "-") for n in names if n != "bias"]
    flags += ["--preset", "--out", "--quiet"]
    for flag in flags:
        assert flag in text, flag
    # ... and the help says what is valid, the default and when an option matters
    assert "{none,hard,pcf,vsm,msm,msm16,evsm2,evsm4}" in text and "{none,ls,as,mbvo}" in text
    assert "vsm/msm/msm16/evsm2/evsm4 only" in text and "ls only" in text
    assert "mbvo only" in text and "evsm4 only" in text and "{hamburger,hausdorff}" in text
    assert "default: 1280)" in text and "(default: sushi-bar)" in text
    assert "(a whole number from 1 to 8; default: 3)" in text  # --cascades: range and default


def test_help_and_render_docstring_state_the_same_defaults_rule(capsys):
    from softrice.settings import DEFAULTS_RULE, preset_differences

    flat = " ".join(help_text(capsys, "render").split())
    assert DEFAULTS_RULE in flat and DEFAULTS_RULE in " ".join(sr.render.__doc__.split())
    # the rule names exactly the options where render() and the CLI's preset differ ...
    differences = preset_differences()
    assert set(differences) == {"cascades", "shadow_size", "shadow_filter", "stabilize",
                                "obscurance", "obscurance_ramp"}  # fmt: skip
    for name, (api, cli_value) in differences.items():
        assert f"{name}={api!r} (softrice render: {cli_value!r})" in DEFAULTS_RULE
    # ... and they do: render()'s signature against what the CLI passes without options
    signature = inspect.signature(sr.render).parameters
    kw = cli.render_kwargs(cli.parse(["render"]))
    differ = {k for k, v in kw.items() if k != "bias" and signature[k].default != v}
    assert differ == set(differences)


def test_top_level_help_lists_the_commands(capsys):
    text = help_text(capsys)
    for command in ("render", "scenes", "lessons"):
        assert command in text


def test_bad_option_value_is_one_line_and_status_2(capsys):
    assert cli.main(["render", "--width", "wide"]) == 2
    line = error_line(capsys.readouterr().err)
    assert "--width" in line and "'wide'" in line and "softrice render --help" in line
    assert cli.main(["render", "--shadow-filter", "blurry"]) == 2
    line = error_line(capsys.readouterr().err)
    assert "blurry" in line and "msm16" in line  # the valid choices are listed
    assert cli.main(["render", "--bogus"]) == 2  # named with the command's own help
    line = error_line(capsys.readouterr().err)
    assert "unrecognized arguments: --bogus" in line and "softrice render --help" in line
    assert cli.main(["render", "--cascades", "9"]) == 2
    assert "cascades must be a whole number from 1 to 8, got 9" in error_line(
        capsys.readouterr().err
    )
    assert cli.main(["render", "--obscurance-radius", "-1"]) == 2
    assert "a number > 0, got -1.0" in error_line(capsys.readouterr().err)


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["--shadow-filter", "PCF"], "got 'PCF' (did you mean 'pcf'?)"),
        (["--partition", "sdms"], "got 'sdms' (did you mean 'sdsm'?)"),
        (["--preset", "Fast"], "preset must be one of fast, balanced, accurate, got 'Fast' "
                               "(did you mean 'fast'?)"),
        (["--preset", "slow"], "preset must be one of fast, balanced, accurate, got 'slow' "),
        (["--obscurance", "ssao"], "got 'ssao' (see"),  # nothing close: no guess
    ],
)  # fmt: skip
def test_a_near_miss_is_named(capsys, argv, expected):
    assert cli.main(["render", *argv]) == 2
    assert expected in error_line(capsys.readouterr().err)


def test_unknown_option_exits_2_from_the_console():
    done = run_cli("render", "--widht", "3")
    assert done.returncode == 2
    assert "unrecognized arguments: --widht" in error_line(done.stderr)


# ---------------------------------------------------------------------------------------------
# the exit-status rule: 2 for a command that cannot be carried out as typed, 1 for work that
# failed after it started

MISTAKES = {  # what the user got wrong -> the command ({tmp}: this test's folder)
    "unknown command": ["paint"],
    "unknown option": ["render", "--widht", "3"],
    "bad value": ["render", "--cascades", "many"],
    "value out of range": ["render", "--shadow-size", "8"],
    "bad combination": ["render", "plane", "--shadow-filter", "pcf", "--shadow-msaa", "4"],
    "frame too large for memory": ["render", "plane", "--width", "32768", "--height", "32768",
                                   "--samples", "8"],
    "unknown scene": ["render", "sushi-barr"],
    "missing scene file": ["render", "{tmp}/nothing.toml"],
    "broken scene file": ["render", "{tmp}/broken.toml"],
    "output path is a file": ["render", "plane", "--out", "{tmp}/a-file"],
    "unknown lesson": ["lessons", "99"],
    "lesson number not a number": ["lessons", "one"],
    "unknown tradeoff family": ["tradeoff", "--families", "shadows,nonsense", "--out", "{tmp}/o"],
    "tradeoff's unknown scene": ["tradeoff", "--scene", "nowhere.toml", "--out", "{tmp}/o"],
}  # fmt: skip


@pytest.mark.parametrize("mistake", list(MISTAKES))
def test_every_mistake_in_the_command_exits_2_with_one_line(mistake, tmp_path, capsys):
    (tmp_path / "broken.toml").write_text("[camera\n")
    (tmp_path / "a-file").write_text("keep me")
    argv = [word.format(tmp=tmp_path) for word in MISTAKES[mistake]]
    if argv[0] == "render" and "--out" not in argv:
        argv += ["--out", str(tmp_path / "o")]
    assert cli.main(argv) == cli.EXIT_USAGE == 2
    error_line(capsys.readouterr().err)
    assert not (tmp_path / "o").exists()  # found before any work
    assert (tmp_path / "a-file").read_text() == "keep me"


def test_work_that_fails_after_it_started_exits_1(tmp_path, capsys, monkeypatch):
    def full_disk(frame, out, clip=None):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(cli, "save", full_disk)
    argv = ["render", "plane", *TINY, "--out", str(tmp_path / "o"), "--quiet"]
    assert cli.main(argv) == cli.EXIT_FAILED == 1
    assert "No space left on device" in error_line(capsys.readouterr().err)


# ---------------------------------------------------------------------------------------------
# presets


def test_no_options_mean_the_balanced_look():
    args = cli.parse(["render"])
    kw = cli.render_kwargs(args)
    assert args.scene == "sushi-bar" and (args.width, args.height) == (1280, 720)
    # the balanced preset of the tradeoff report: SDSM + stabilised hard lookups + MBVO
    assert (kw["partition"], kw["shadow_filter"], kw["obscurance"]) == ("sdsm", "hard", "mbvo")
    assert (kw["cascades"], kw["shadow_size"], kw["stabilize"]) == (3, None, "full")  # auto
    assert kw["shadow_size_max"] == 2048
    assert args.explicit == set()


@pytest.mark.parametrize("name", ["fast", "balanced", "accurate"])
def test_preset_sets_its_values(name):
    for argv in (["render", "--preset", name], ["render", f"--preset={name}"]):
        kw = cli.render_kwargs(cli.parse(argv))
        for key, value in PRESETS[name].items():
            if key == "bias":
                assert kw["bias"] == (value or Bias())
            else:
                assert kw[key] == (None if value == "auto" else value), (name, key)  # auto: None


def test_explicit_options_win_over_the_preset():
    args = cli.parse(["render", "--preset", "fast", "--cascades", "3", "--shadow-size", "128",
                      "--obscurance", "none", "--shadow-filter", "pcf",
                      "--bias-slope", "2.5"])  # fmt: skip
    kw = cli.render_kwargs(args)
    assert (kw["cascades"], kw["shadow_size"], kw["obscurance"]) == (3, 128, None)
    assert kw["partition"] == PRESETS["fast"]["partition"]  # not given: the preset's
    assert kw["bias"] == Bias(constant=Bias().constant, slope=2.5, normal=Bias().normal)
    assert args.explicit == {"preset", "cascades", "shadow_size", "obscurance", "shadow_filter",
                             "bias_slope"}  # fmt: skip
    # the same option before --preset wins too
    late = cli.render_kwargs(cli.parse(["render", "--cascades", "3", "--preset", "fast"]))
    assert late["cascades"] == 3


def test_a_preset_value_the_chosen_technique_ignores_is_dropped():
    # whatever "accurate" sets for moment maps or line sampling, pcf + area sampling drop it
    args = cli.parse(["render", "--preset", "accurate", "--shadow-filter", "pcf",
                      "--obscurance", "as"])  # fmt: skip
    cli.check_combinations(args)  # not an error: the user did not ask for those values
    kw = cli.render_kwargs(args)
    for key in ("shadow_msaa", "shadow_blur", "msm_alpha", "obscurance_samples",
                "obscurance_ramp"):  # fmt: skip
        assert key not in kw
    assert "pcf_taps" in kw and kw["obscurance"] == "as"


def test_help_shows_the_chosen_presets_defaults(capsys):
    fast = help_text(capsys, "render", "--preset", "fast")
    cascades = PRESETS["fast"].get("cascades", 4)
    block = fast[fast.index("\n  --cascades N") :].split("--shadow-size")[0]
    assert f"default: {cascades})" in " ".join(block.split())


# ---------------------------------------------------------------------------------------------
# errors leave the output folder as it was


def test_bad_combination_is_a_usage_error(tmp_path, capsys):
    out = tmp_path / "o"
    argv = ["render", "plane", *TINY, "--out", str(out)]
    assert cli.main([*argv, "--shadow-filter", "pcf", "--shadow-msaa", "4"]) == 2
    line = error_line(capsys.readouterr().err)
    assert "--shadow-msaa" in line and "vsm" in line and "pcf" in line
    assert cli.main([*argv, "--obscurance", "mbvo", "--obscurance-samples", "64"]) == 2
    assert "--obscurance ls" in error_line(capsys.readouterr().err)
    assert cli.main([*argv, "--shadow-filter", "none", "--cascades", "2"]) == 2
    assert "--cascades" in error_line(capsys.readouterr().err)
    assert cli.main([*argv, "--partition", "sdsm", "--lam", "0.9"]) == 2
    assert "--partition pssm" in error_line(capsys.readouterr().err)
    assert not out.exists()


def test_missing_scene_file(tmp_path, capsys):
    missing = tmp_path / "nothing.toml"
    assert cli.main(["render", str(missing), "--out", str(tmp_path / "o")]) == 2
    assert str(missing) in error_line(capsys.readouterr().err)
    assert not (tmp_path / "o").exists()


def test_unknown_scene_name_lists_the_builtins(tmp_path, capsys):
    assert cli.main(["render", "sushi-barr", "--out", str(tmp_path / "o")]) == 2
    line = error_line(capsys.readouterr().err)
    assert all(name in line for name in sr.builtin_scenes())
    assert not (tmp_path / "o").exists()


def test_broken_toml_scene(tmp_path, capsys):
    scene = tmp_path / "broken.toml"
    scene.write_text('[camera]\neye = [0, 1, 5\ntarget = "nowhere"\n')  # unclosed array
    out = tmp_path / "o"
    assert cli.main(["render", str(scene), "--out", str(out)]) == 2
    assert str(scene) in error_line(capsys.readouterr().err)
    assert not out.exists()


@pytest.mark.skipif(os.geteuid() == 0, reason="root can write into read-only folders")
def test_unwritable_folder(tmp_path, capsys):
    locked = tmp_path / "locked"
    locked.mkdir()
    (locked / "old.png").write_bytes(b"old")
    locked.chmod(0o500)
    try:
        for out, problem in ((locked, "is not writable"), (locked / "new" / "deeper",
                                                           "cannot create")):  # fmt: skip
            assert cli.main(["render", "plane", *TINY, "--out", str(out)]) == 2
            line = error_line(capsys.readouterr().err)
            assert problem in line and "Permission denied" in line and "--out" in line
        assert snapshot(locked) == {"old.png": b"old"}
    finally:
        locked.chmod(0o700)


def test_unwritable_folder_is_found_by_trying_and_left_as_it_was(tmp_path, capsys, monkeypatch):
    def refuse(folder):  # what a read-only disk (or folder, for a normal user) answers
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(cli, "_probe", refuse)
    out = tmp_path / "new" / "deeper"
    assert cli.main(["render", "plane", *TINY, "--out", str(out)]) == 2
    assert "not writable (Permission denied)" in error_line(capsys.readouterr().err)
    assert list(tmp_path.iterdir()) == []  # the folders made to try it are gone


def test_compile_notice_says_once_that_kernels_compile_and_nothing_when_cached():
    from numba import njit

    @njit
    def twice(x):
        return 2 * x

    stream = io.StringIO()
    with cli.CompileNotice(stream, seconds=12) as notice:
        assert cli.CompileNotice.active is notice and not notice.shown
        twice(1)  # compiles (int64)
        twice(1.5)  # compiles again (float64): still one line
        assert notice.shown  # render's "done:" line then says its timings include compiling
    assert cli.CompileNotice.active is None
    lines = stream.getvalue().splitlines()
    assert len(lines) == 1 and "compiling the Numba kernels" in lines[0] and "12 s" in lines[0]
    quiet = io.StringIO()
    with cli.CompileNotice(quiet):
        twice(2)  # already compiled: no compile event
    assert quiet.getvalue() == ""
    twice(3.0 + 1j)  # after the block the listener is gone
    assert quiet.getvalue() == ""


@pytest.mark.skipif(not Path("/proc/self").is_dir(), reason="needs Linux's /proc")
def test_folder_that_cannot_be_created(capsys):
    out = "/proc/softrice-cannot-exist/out"  # not even root can make folders in /proc
    assert cli.main(["render", "plane", *TINY, "--out", out]) == 2
    assert "cannot create output folder" in error_line(capsys.readouterr().err)


def test_output_path_is_a_file(tmp_path, capsys):
    target = tmp_path / "a-file"
    target.write_text("keep me")
    args = cli.parse(["render", "plane", *TINY, "--out", str(target)])
    stream = io.StringIO()
    with pytest.raises(ValueError, match="not a folder"):
        cli.render_command(args, cli.Progress(stream, after=0.0, watch=False))
    assert "raster" not in stream.getvalue()  # checked before any rendering
    assert target.read_text() == "keep me"


class BrokenFrame:
    """A frame whose save writes one file and then fails, as a full disk would."""

    def save(self, folder):
        (Path(folder) / "image.png").write_bytes(b"half")
        raise OSError(28, "No space left on device")


def test_a_failed_save_leaves_the_folder_as_it_was(tmp_path):
    fresh = tmp_path / "fresh" / "out"
    with pytest.raises(OSError):
        cli.save(BrokenFrame(), fresh)
    assert not (tmp_path / "fresh").exists()
    used = tmp_path / "used"
    used.mkdir()
    (used / "image.png").write_bytes(b"the previous render")
    before = snapshot(used)
    with pytest.raises(OSError):
        cli.save(BrokenFrame(), used)
    assert snapshot(used) == before


def test_render_writes_pngs_and_says_where(tmp_path, capsys):
    out = tmp_path / "render"
    assert cli.main(["render", "box-on-plane", *TINY, "--out", str(out), "--quiet"]) == 0
    names = {p.name for p in out.iterdir()}
    assert {"image.png", "obscurance.png", "visibility.png", "contact_sheet.png",
            "frame.json"} <= names  # fmt: skip
    assert not [n for n in names if n.startswith(".")]  # the staging folder is gone
    captured = capsys.readouterr()
    assert str(out / "image.png") in captured.out and captured.err == ""


# ---------------------------------------------------------------------------------------------
# progress


class FakeClock:
    """Each reading is ``step`` seconds later than the last."""

    def __init__(self, step: float):
        self.now, self.step = 0.0, step

    def __call__(self) -> float:
        self.now += self.step
        return self.now


def test_progress_holds_messages_until_a_second_has_passed():
    times = iter([0.0, 0.2, 0.5, 1.1, 1.4])  # the start, then one reading per message
    stream = io.StringIO()
    p = cli.Progress(stream, after=1.0, clock=lambda: next(times), watch=False)
    p("raster")
    p("gbuffer")
    assert stream.getvalue() == ""  # 0.5 s in: nothing yet
    p("shadow maps: 4 cascades")
    p.finish("done")
    assert stream.getvalue().splitlines() == [
        "[  0.2 s] raster",
        "[  0.5 s] gbuffer",
        "[  1.1 s] shadow maps: 4 cascades",
        "[  1.4 s] done",
    ]


def test_progress_timer_prints_held_messages_while_a_stage_runs():
    stream = io.StringIO()
    p = cli.Progress(stream, after=0.05)
    p("raster: compiling")
    p.timer.join(5.0)  # the timer fires after 0.05 s although no new message came
    assert LINE.match(stream.getvalue()) and "raster: compiling" in stream.getvalue()


def _render(tmp_path, step: float) -> list[str]:
    args = cli.parse(["render", "box-on-plane", *TINY, "--out", str(tmp_path / "o"), "--cascades",
                      "2", "--obscurance", "ls", "--obscurance-samples", "4"])  # fmt: skip
    stream = io.StringIO()
    progress = cli.Progress(stream, after=1.0, clock=FakeClock(step), watch=False)
    assert cli.render_command(args, progress) == 0
    return stream.getvalue().splitlines()


def test_a_slow_render_shows_its_stages(tmp_path):
    lines = _render(tmp_path, step=0.25)  # every clock reading 0.25 s later: a slow render
    assert lines and all(LINE.match(line) for line in lines)
    text = "\n".join(lines)
    for stage in ("raster", "gbuffer", "shadow maps", "shadow lookup", "obscurance", "shading",
                  "done"):  # fmt: skip
        assert stage in text, stage
    assert re.search(r"shadow maps: .*2 cascades", text)
    assert "4 samples" in text
    stamps = [float(line[1:6]) for line in lines]
    assert stamps == sorted(stamps)


def test_a_fast_render_and_quiet_show_nothing(tmp_path, capsys):
    assert _render(tmp_path, step=0.0) == []
    out = tmp_path / "q"
    assert cli.main(["render", "plane", *TINY, "--out", str(out), "--quiet"]) == 0
    assert capsys.readouterr().err == ""


# ---------------------------------------------------------------------------------------------
# scenes and lessons


def test_scenes_lists_the_builtins(capsys):
    assert cli.main(["scenes"]) == 0
    printed = capsys.readouterr().out
    for name in sr.builtin_scenes():
        assert name in printed


def test_lessons_lists_every_lesson_file(capsys):
    assert cli.main(["lessons"]) == 0
    lines = capsys.readouterr().out.splitlines()
    files = sorted(LESSONS.glob("[0-9][0-9]_*.py"))
    assert files
    for path in files:
        number, name = path.stem[:2], path.stem[3:]
        ours = [line for line in lines if line.startswith(f"{number}  {name} ")]
        assert len(ours) == 1, path.stem
        assert len(ours[0].split()) > 2  # and its docstring's first line
    assert cli.lesson_summary(LESSONS / "01_triangles.py").startswith("Triangles:")


def test_lessons_readme_indexes_every_lesson_in_order():
    text = (LESSONS / "README.md").read_text()
    files = sorted(LESSONS.glob("[0-9][0-9]_*.py"))
    where = [text.find(f"(`{path.name}`)") for path in files]
    assert -1 not in where and where == sorted(where)  # each lesson, in number order
    for path in files:  # and its committed key image, or one the lesson writes
        if f"(images/{path.stem}.png)" in text:
            assert (LESSONS / "images" / f"{path.stem}.png").is_file()
            continue
        key = re.search(rf"\(\.\./lessons-out/{path.stem}/step\d\d_(\w+)\.png\)", text)
        assert key, path.stem
        assert f'"{key[1]}"' in path.read_text(), (path.stem, key[1])  # a picture it names


def test_lessons_runs_one(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(sys, "stdin", io.StringIO(""))  # never waits for Enter
    out = tmp_path / "l1"
    argv = ["lessons", "1", "--no-pause", "--width", "32", "--height", "18", "--out", str(out)]
    assert cli.main(argv) == 0
    assert sorted((out / "01_triangles").glob("step01_*.png"))  # --out DIR: DIR/NN_name/
    assert "Lesson 01" in capsys.readouterr().out


def test_lessons_errors(tmp_path, capsys, monkeypatch):
    assert cli.main(["lessons", "99"]) == 2
    line = error_line(capsys.readouterr().err)
    assert "no lesson 99" in line and "1, 2" in line  # and the valid numbers
    assert cli.main(["lessons", "one"]) == 2
    error_line(capsys.readouterr().err)
    monkeypatch.setattr(cli, "lessons_dir", lambda: tmp_path / "nowhere")
    assert cli.main(["lessons"]) == 1
    line = error_line(capsys.readouterr().err)
    assert str(tmp_path / "nowhere") in line and "pip install -e" in line


def test_tradeoff_is_wired_into_the_cli(capsys, tmp_path):
    assert cli.main(["tradeoff", "--help"]) == 0
    out = capsys.readouterr().out
    assert "--quick" in out and "--families" in out
    assert cli.main(["tradeoff", "--families", "nonsense", "--out", str(tmp_path / "t")]) == 2
    assert "nonsense" in error_line(capsys.readouterr().err)
    assert not (tmp_path / "t" / "tradeoff.md").exists()


def test_a_second_render_into_the_same_folder_leaves_no_stale_files(tmp_path):
    out = tmp_path / "out"
    (out).mkdir()
    (out / "notes.txt").write_text("mine")  # not a frame file: kept
    common = ["render", "box-on-plane", "--out", str(out), "--quiet", "--shadow-size", "64"]
    assert cli.main([*common, "--width", "24", "--height", "16", "--cascades", "4"]) == 0
    assert (out / "shadow_map_3.png").exists()
    assert cli.main([*common, "--width", "24", "--height", "16", "--cascades", "1"]) == 0
    names = {p.name for p in out.iterdir()}
    assert "shadow_map_0.png" in names and "shadow_map_3.png" not in names
    assert "notes.txt" in names


def test_frames_write_an_animation_and_the_shimmer(tmp_path, capsys):
    out = tmp_path / "path"
    argv = ["render", "box-on-plane", "--out", str(out), "--width", "48", "--height", "27",
            "--shadow-size", "128", "--obscurance", "none", "--frames", "3", "--path", "turn",
            "--quiet"]  # fmt: skip
    assert cli.main(argv) == 0
    names = {p.name for p in out.iterdir()}
    assert {"frame_000.png", "frame_001.png", "frame_002.png", "animation.gif", "motion.json",
            "index.html", "image.png", "contact_sheet.png", "frame.json"} <= names  # fmt: skip
    import json

    import imageio.v3 as iio

    motion = json.loads((out / "motion.json").read_text())
    assert motion["frames"] == 3 and len(motion["seconds"]) == 3
    assert 0.0 <= motion["shimmer"] <= 1.0 and motion["points"] > 0
    assert iio.imread(out / "animation.gif", index=None).shape[:3] == (3, 27, 48)
    assert "animation.gif" in (out / "index.html").read_text()
    # a still render into the same folder removes the path's files
    assert cli.main(argv[:-5] + ["--quiet"]) == 0
    assert not {"frame_001.png", "animation.gif", "motion.json"} & {p.name for p in out.iterdir()}


BAD_MOTION = [["--frames", "0"], ["--frames", "many"], ["--path", "orbit"],
              ["--frames", "2", "--path", "keyframes"], ["--path", "turn"]]  # fmt: skip


@pytest.mark.parametrize("bad", BAD_MOTION)
def test_bad_motion_options_exit_2(tmp_path, capsys, bad):
    argv = ["render", "box-on-plane", "--out", str(tmp_path / "x"), "--width", "16",
            "--height", "9", "--quiet", *bad]  # fmt: skip
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert ("keyframes" in err) or ("--frames" in err) or ("--path" in err)


def test_split_balance_and_texel_shape_flags_reach_the_frame(tmp_path, capsys):
    out = tmp_path / "o"
    argv = ["render", "plane", *TINY, "--out", str(out), "--partition", "sdsm"]
    assert cli.main([*argv, "--splits", "kmeans", "--balance", "samples"]) == 2
    assert "--splits adaptive" in error_line(capsys.readouterr().err)
    flags = ["--splits", "adaptive", "--balance", "samples", "--texel-shape", "rectangular"]
    assert cli.main([*argv, *flags, "--quiet"]) == 0
    recorded = json.loads((out / "frame.json").read_text())["settings"]
    assert (recorded["splits"], recorded["balance"], recorded["texel_shape"]) == (
        "adaptive", "samples", "rectangular")  # fmt: skip
