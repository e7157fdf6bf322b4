"""The ``softrice`` command line: ``render``, ``scenes`` and ``lessons``.

    softrice render                         # the sushi bar, balanced preset, into ./softrice-out
    softrice render box-on-plane --out out/ --width 640 --height 360 --preset fast
    softrice render my_scene.toml --shadow-filter pcf --obscurance none
    softrice scenes                         # list the built-in scenes
    softrice lessons                        # list the step-through lessons
    softrice lessons 3 --no-pause           # run lesson 03 (extra arguments go to the lesson)

``render``'s flags are the rows of ``softrice.settings.OPTIONS`` (the table of
``softrice.render``'s options: type, default, range, help, stage); their values start from
``softrice.settings.PRESETS[--preset]`` (default "balanced") on top of the table's defaults,
and options given on the command line win over the preset (``settings.DEFAULTS_RULE`` says
where that differs from ``softrice.render()``'s defaults; ``--help`` prints it). An option
given explicitly for a technique that does not use it (``--shadow-msaa 4 --shadow-filter
pcf``) is an error; a preset's value for a technique that is not chosen is simply not used.

Errors print one line ``softrice: error: <problem and fix>``. The exit status follows one
rule: 2 if the command cannot be carried out as typed (an unknown command or option, a bad
value or combination, an unknown scene or lesson, a scene file that is missing or not a
scene, an ``--out`` that is a file or cannot be created or written), 1 if the work failed
after it started (writing the files, a lesson that fails, no lessons installed), 130 on
Ctrl-C. The output folder is checked before rendering (by a probe that leaves no trace) and
written after it, the files moved in from a staging folder, so a failure leaves it as it
was.
"""

from __future__ import annotations

import argparse
import ast
import gc
import os
import shutil
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import TextIO

from numba.core import event

from softrice import validation
from softrice.settings import (
    BIAS_OPTIONS,
    CLI_PRESET,
    DEFAULTS_RULE,
    OPTIONS,
    PRESETS,
    STAGES,
    TABLE,
    Option,
    applies,
    defaults,
    spell,
    used_with,
)
from softrice.shadows.pcf import Bias

DEFAULT_OUT = "softrice-out"
DEFAULT_PRESET = CLI_PRESET  # "balanced"
#: Exit statuses: the one rule of the command line (tests/test_cli.py checks each case).
EXIT_OK, EXIT_FAILED, EXIT_USAGE = 0, 1, 2


class UsageError(ValueError):
    """The command cannot be carried out as typed (exit status 2): a bad option, value or
    combination, an unknown scene or lesson, a scene file that is missing or not a scene,
    an --out that cannot be used."""


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors: ``softrice: error: ...`` and where to look."""

    def error(self, message: str):  # type: ignore[override]
        self.exit(EXIT_USAGE, f"softrice: error: {message} (see `{self.prog} --help`)\n")


# ---------------------------------------------------------------------------------------------
# the options of `softrice render`: one flag per row of softrice.settings.OPTIONS


def render_defaults(preset: str | None = DEFAULT_PRESET) -> dict[str, object]:
    """The values the render options start from: the table's defaults (``render()``'s) with
    the preset's settings on top (keys are table names: ``bias`` as its three numbers)."""
    return {**defaults(), **(PRESETS[preset] if preset else {})}


def _preset_name(text: str) -> str:
    """argparse's ``type`` for ``--preset``: a name of ``PRESETS``, else the one-line error."""
    if text not in PRESETS:
        raise argparse.ArgumentTypeError(
            f"preset must be one of {', '.join(PRESETS)}, got {text!r}"
            f"{validation.suggestion(text, PRESETS)}"
        )
    return text


def _type(option: Option) -> Callable[[str], object]:
    """argparse's ``type`` for a row: the row's parser, its message the one-line error."""

    def convert(text: str) -> object:
        try:
            return option.parse(text)
        except ValueError as e:
            raise argparse.ArgumentTypeError(str(e)) from None

    return convert


def _group(o: Option) -> str:
    # an option of several stages (the seed) is listed with the frame's own options
    return o.stages[0] if len(o.stages) == 1 else "raster"


def _words(decider: str, used: tuple) -> list[str]:
    """How the command line writes ``used``: None of an option with an auto is "auto"."""
    auto = bool(TABLE[decider].auto)
    return list(dict.fromkeys("auto" if v is None and auto else spell(v) for v in used))


def _help(o: Option, default: object) -> str:
    rule = used_with(o)
    only = f"{'/'.join(_words(*rule))} only: " if rule else ""
    shown = "auto" if default is None and o.auto else spell(default)
    valid = "" if o.choices else f"{o.describe(none='auto')}; "
    return f"{only}{o.help} ({valid}default: {shown})".replace("%", "%%")


def _add_option(group: argparse._ArgumentGroup, o: Option, default: object) -> None:
    metavar = "{" + ",".join(spell(c) for c in o.choices) + "}" if o.choices else o.metavar
    group.add_argument(o.flag, dest=o.name, type=_type(o), default=default, metavar=metavar,
                       help=_help(o, default))  # fmt: skip


def _add_render_options(p: argparse.ArgumentParser, d: dict[str, object], preset: str) -> None:
    """Every row of the table as a flag, grouped by stage; ``d`` holds the defaults."""
    p.add_argument(
        "scene",
        nargs="?",
        default="sushi-bar",
        help="a built-in scene name (`softrice scenes` lists them), a TOML scene file (see "
        "assets/spot-on-plane.toml) or any mesh file trimesh reads (default: sushi-bar)",
    )
    groups = {stage: p.add_argument_group(*text) for stage, text in STAGES.items()}
    first = groups["raster"]
    first.add_argument(
        "--preset",
        type=_preset_name,
        default=preset,
        help="named settings of the options below, from the speed/accuracy measurements "
        "(softrice.settings.PRESETS; README, 'Recommended settings'): fast, balanced "
        f"(SDSM + MBVO) or accurate; options you give explicitly win (default: {preset})",
    )
    first.add_argument(
        "--out",
        default=DEFAULT_OUT,
        metavar="DIR",
        help=f"folder for the PNGs and frame.json (default: {DEFAULT_OUT})",
    )
    first.add_argument(
        "--quiet",
        action="store_true",
        help="no progress lines on stderr (they appear only for renders that take "
        "more than a second)",
    )
    for o in OPTIONS:
        _add_option(groups[_group(o)], o, d[o.name])
    _add_motion_options(p)


MAX_FRAMES = 1000


def _frame_count(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        n = 0
    if not 1 <= n <= MAX_FRAMES:
        raise argparse.ArgumentTypeError(
            f"frames must be a whole number from 1 to {MAX_FRAMES}, got {text!r}"
        )
    return n


def _add_motion_options(p: argparse.ArgumentParser) -> None:
    from softrice.motion import SCENE_PATHS

    g = p.add_argument_group(
        "motion", "a moving camera (softrice.motion): every frame rendered with the options "
        "above; frame_000.png..., animation.gif, motion.json and index.html next to the first "
        "frame's buffers, and the shimmer of shadow edges measured",
    )  # fmt: skip
    g.add_argument("--frames", type=_frame_count, default=1, metavar="N",
                   help=f"frames to render, 1..{MAX_FRAMES} (default: 1, a still)")  # fmt: skip
    g.add_argument("--path", choices=SCENE_PATHS, default="strafe",
                   help="dolly (forward), strafe (sideways), turn (a 1 degree yaw), sway "
                   "(forward and back again) or the scene's own [[keyframe]] cameras (TOML) "
                   "(default: strafe)")  # fmt: skip


#: option -> (the option that decides whether it is used, the values for which it is used)
APPLIES: dict[str, tuple[str, tuple]] = {o.name: o.applies for o in OPTIONS if o.applies}


def _flag(name: str) -> str:
    return TABLE[name].flag


def _unused_because(values: dict[str, object], name: str) -> tuple[str, tuple] | None:
    """The first (decider, values) on ``name``'s chain that ``values`` does not meet."""
    while name in APPLIES:
        decider, used = APPLIES[name]
        if values[decider] not in used:
            return decider, used
        name = decider
    return None


def check_combinations(args: argparse.Namespace) -> None:
    """Raise :class:`UsageError` for an option given explicitly that the chosen technique
    does not use, naming the option and the choice that would use it."""
    values = vars(args)
    if "path" in args.explicit and values.get("frames", 1) == 1:
        raise UsageError(
            "--path only matters with --frames 2 or more, but --frames is 1: drop --path or "
            "give --frames N"
        )
    for name in sorted(args.explicit & set(APPLIES)):
        reason = _unused_because(values, name)
        if reason is not None:
            decider, used = reason
            shown = " or ".join(_words(decider, used))
            raise UsageError(
                f"{_flag(name)} only matters with {_flag(decider)} {shown}, but "
                f"{_flag(decider)} is {spell(values[decider])}: drop {_flag(name)} or choose "
                f"{_flag(decider)} {_words(decider, used)[0]}"
            )


def render_kwargs(args: argparse.Namespace) -> dict[str, object]:
    """The keyword arguments of ``softrice.render`` for parsed ``render`` options; an option
    the chosen technique does not use is left out (render keeps its own default)."""
    values = vars(args)
    kwargs = {
        name: values[name]
        for name in TABLE
        if name not in ("width", "height") and applies(values, name)
    }
    biases = [kwargs.pop(name, None) for name in BIAS_OPTIONS]
    if all(b is not None for b in biases):
        kwargs["bias"] = Bias(*biases)
    return kwargs


def _build(
    defaults: dict[str, object], preset: str, tradeoff_options: bool = True
) -> tuple[argparse.ArgumentParser, object]:
    parser = _Parser(
        prog="softrice",
        description="A software rasterizer and teaching kit for real-time shadows and obscurance.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    render = sub.add_parser(
        "render",
        help="render a scene and write its image and every buffer as PNG",
        description="Render a scene from its camera and write image.png, every intermediate "
        "buffer (depth, normals, albedo, triangle ids, shadow maps, visibility, obscurance, "
        "...) as PNG, contact_sheet.png of them all and frame.json with the settings and "
        "the time of each stage. Without options: the sushi bar at 1280x720 with the "
        f"balanced preset (SDSM + MBVO). Defaults: {DEFAULTS_RULE}",
        epilog=f"Exit status: {EXIT_USAGE} if the command cannot be carried out as typed (a "
        "bad option, value or combination, an unknown scene or lesson, a missing or broken "
        f"scene file, an unusable --out), {EXIT_FAILED} if the work failed after it started.",
    )
    _add_render_options(render, defaults, preset)
    sub.add_parser("scenes", help="list the built-in scenes",
                   description="List the built-in scenes with what each shows.")  # fmt: skip
    lessons = sub.add_parser(
        "lessons",
        help="list the step-through lessons, or run one",
        description="Without a number: list the lessons in lessons/ with one line each. "
        "With a number: run that lesson here; the arguments after it go to the lesson "
        "(e.g. `softrice lessons 3 --no-pause --width 480 --height 270`; `softrice lessons 3 "
        "--help` lists them). Pictures go to lessons-out/NN_name/.",
    )
    lessons.add_argument("number", nargs="?", help="the lesson's number, e.g. 3 or 03")
    lessons.add_argument("lesson_args", nargs=argparse.REMAINDER, help="the lesson's options")
    sweep = sub.add_parser(
        "tradeoff",
        help="measure every technique's time against its error; tables and plots",
        description="Sweep the parameters of every technique (shadows, obscurance, "
        "precision, the rasterizer), time each setting (warm-up, then repeated rounds) and "
        "measure its error against ground truth. Writes tradeoff.md, tradeoff.json and one "
        "error-against-time plot per family, with the Pareto front marked.",
    )  # fmt: skip
    if tradeoff_options:  # the sweeps' modules are imported only for their own command
        from softrice import tradeoff

        tradeoff.add_arguments(sweep)
    return parser, render


def parse(argv: list[str]) -> argparse.Namespace:
    """Parse a command line. For ``render``, the defaults come from ``--preset`` (parsed
    first) and ``args.explicit`` is the set of options given on the command line; raises
    SystemExit(2) with a one-line message on a bad option."""
    argv = list(argv)
    preset = DEFAULT_PRESET
    if argv[:1] == ["render"]:
        early = argparse.ArgumentParser(add_help=False, allow_abbrev=False)
        early.add_argument("--preset")
        known, _ = early.parse_known_args(argv[1:])
        if known.preset in PRESETS:
            preset = known.preset  # a bad name is reported by the full parser below
    defaults = render_defaults(preset)
    parser, render = _build(defaults, preset, tradeoff_options=argv[:1] == ["tradeoff"])
    args, extra = parser.parse_known_args(argv)
    if extra:  # named by the command they were given to, with that command's help
        (render if args.command == "render" else parser).error(
            f"unrecognized arguments: {' '.join(extra)}"
        )
    if args.command == "render":
        # parse again with a marker as every default: what is not the marker was given
        marker = object()
        dests = {a.dest for a in render._actions if a.dest != "help"}
        render.set_defaults(**dict.fromkeys(dests, marker))
        given = vars(parser.parse_args(argv))
        args.explicit = {k for k in dests if given[k] is not marker}
    return args


# ---------------------------------------------------------------------------------------------
# progress on stderr


class Progress:
    """``render(progress=...)``'s callback: prints ``[  1.3 s] message`` lines on ``stream``.

    Nothing shows for work that ends within ``after`` seconds: messages are held back until
    that much time has passed (then the held ones are printed with their own times). With
    ``watch`` a timer prints them as soon as ``after`` passes even if no new message comes
    (a stage that runs long, e.g. the first run's Numba compilation). ``clock`` is
    replaceable for tests.
    """

    def __init__(
        self,
        stream: TextIO | None = None,
        after: float = 1.0,
        clock: Callable[[], float] = time.perf_counter,
        watch: bool = True,
    ):
        self.stream = stream
        self.after = after
        self.clock = clock
        self.start = clock()
        self.held: list[tuple[float, str]] = []
        self.showing = False
        self.lock = threading.Lock()
        self.timer = None
        if watch and after > 0:
            self.timer = threading.Timer(after, self._due)
            self.timer.daemon = True
            self.timer.start()

    def __call__(self, message: str) -> None:
        with self.lock:
            now = self.clock() - self.start
            self.held.append((now, message))
            if self.showing or now >= self.after:
                self._flush()

    def finish(self, message: str) -> None:
        """The last line (shown only if the work took ``after`` seconds or more)."""
        self.close()
        self(message)

    def close(self) -> None:
        """Stop the timer; held messages stay unprinted."""
        if self.timer is not None:
            self.timer.cancel()

    def _due(self) -> None:
        with self.lock:
            self._flush()

    def _flush(self) -> None:
        self.showing = True
        stream = self.stream or sys.stderr
        for seconds, message in self.held:
            print(f"[{seconds:5.1f} s] {message}", file=stream, flush=True)
        self.held.clear()


def _silent(message: str) -> None:
    pass


#: Seconds the first ``softrice render`` takes on an empty Numba cache, compiling on two
#: processes (the "cold" row of ``python benchmarks/startup.py``: 12.3-12.8 s in three runs on
#: the 2-core Xeon VM; benchmarks/RESULTS.md, "Issue 15, sixth pass").
FIRST_COMPILE_S = 12


class CompileNotice(event.Listener):
    """Prints one line on ``stream`` when Numba starts compiling a kernel (an empty or
    stale cache, e.g. the first run after installing): what is happening and for how long.

    Use as a context manager around the work; a cached run prints nothing. It listens to
    Numba's ``numba:compile`` event, which fires only when a kernel is not in the cache.
    """

    active: CompileNotice | None = None  # the notice listening now, if any

    def __init__(self, stream: TextIO | None = None, seconds: float = FIRST_COMPILE_S):
        self.stream = stream
        self.seconds = seconds
        self.shown = False

    def __enter__(self) -> CompileNotice:
        event.register("numba:compile", self)
        CompileNotice.active = self
        return self

    def __exit__(self, *exc) -> None:
        event.unregister("numba:compile", self)
        CompileNotice.active = None

    def on_start(self, ev: event.Event) -> None:
        if not self.shown:
            self.shown = True
            print(f"softrice: compiling the Numba kernels this run needs (up to about "
                  f"{self.seconds:.0f} s on two cores on a first run; they are cached for the "
                  "next runs)", file=self.stream or sys.stderr, flush=True)  # fmt: skip

    def on_end(self, ev: event.Event) -> None:
        pass


# ---------------------------------------------------------------------------------------------
# render


def _load(scene: str, seed: int):
    """The scene a command-line word names; :class:`UsageError` if there is none."""
    from softrice.scenes import builtin_scene, builtin_scenes
    from softrice.scenes.files import load_scene

    if scene in builtin_scenes():
        return builtin_scene(scene, seed=seed)
    if Path(scene).suffix or Path(scene).exists():
        try:
            return load_scene(scene)
        except FileNotFoundError as e:
            raise UsageError(f"{e}: give an existing .toml or mesh file, or a built-in scene "
                             "(`softrice scenes` lists them)") from None  # fmt: skip
        except ValueError as e:  # not a valid scene or mesh file
            raise UsageError(str(e)) from e
    names = ", ".join(builtin_scenes())
    raise UsageError(
        f"unknown scene {scene!r}: give a scene file (.toml or a mesh) or one of: {names}"
    )


def _missing_folders(out: Path) -> list[Path]:
    """The folders of ``out``'s path that do not exist yet, innermost first."""
    missing = []
    while not out.exists() and out != out.parent:
        missing.append(out)
        out = out.parent
    return missing


def _remove(folders: list[Path]) -> None:
    for folder in folders:  # innermost first; stops at the first one not empty
        try:
            folder.rmdir()
        except OSError:
            break


def _probe(folder: Path) -> None:
    """Create and delete a file in ``folder`` (OSError if that is not possible)."""
    fd, name = tempfile.mkstemp(prefix=".softrice-probe-", dir=folder)
    os.close(fd)
    os.unlink(name)


def check_output(out: str | Path) -> None:
    """Raise :class:`UsageError` if the PNGs cannot be written to ``out``. Tries it for real
    (root may write where permissions say no, a read-only disk refuses what they allow) and
    leaves the disk as it was: a probe file is deleted, folders made for the probe removed."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {str(out)!r} is a file, not a folder: choose another --out")
    missing = _missing_folders(out)
    try:
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise UsageError(f"cannot create output folder {str(out)!r} ({e.strerror}): "
                             "choose another --out") from e  # fmt: skip
        try:
            _probe(out)
        except OSError as e:
            raise UsageError(f"output folder {str(out)!r} is not writable ({e.strerror}): "
                             "choose another --out or change its permissions") from e  # fmt: skip
    finally:
        _remove(missing)  # also those a failed mkdir made on the way


def _save_clip(clip, folder: Path) -> list[Path]:
    """The frames and animation of ``clip``, ``motion.json`` and an ``index.html``."""
    import json

    from softrice.motion import shimmer

    paths = clip.save(folder)
    measured = shimmer(clip)
    summary = {"path": clip.path.name, "frames": len(clip.path), "seconds": clip.seconds,
               **measured}  # fmt: skip
    (folder / "motion.json").write_text(json.dumps(summary, indent=2) + "\n")
    rows = "".join(
        f'<figure><img src="{p.name}"><figcaption>{p.stem}</figcaption></figure>'
        for p in paths if p.suffix == ".png"
    )  # fmt: skip
    html = (
        "<!doctype html><meta charset=utf-8><title>softrice: camera path</title>"
        "<style>body{font-family:sans-serif}figure{display:inline-block;margin:4px}"
        "figure img{max-width:320px}</style>"
        f"<h1>{clip.path.name}, {len(clip.path)} frames</h1>"
        f"<p>shimmer: {100 * measured['shimmer']:.3g} % of the fixed surface points seen in "
        f"both frames change lit state per frame ({measured['points']:,} followed; temporal "
        f"std {measured['temporal_std']:.3g})</p>"
        '<p><img src="animation.gif" alt="the animation"></p>'
        '<p><a href="contact_sheet.png">every buffer of the first frame</a></p>' + rows
    )
    (folder / "index.html").write_text(html)
    return [*paths, folder / "motion.json", folder / "index.html"]


def save(frame, out: str | Path, clip=None) -> list[Path]:
    """``frame.save`` (and, for a camera path, the clip's frames, animation and index page)
    into a staging folder inside ``out``, then the files moved into ``out``: a failure
    leaves ``out`` as it was (folders this call created are removed again); files of an
    earlier frame that this one does not write are removed after the move."""
    from softrice.pipeline import remove_stale_frame_files

    out = Path(out)
    missing = _missing_folders(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
        staging = Path(tempfile.mkdtemp(prefix=".softrice-staging-", dir=out))
        try:
            written = frame.save(staging)
            if clip is not None:
                written += _save_clip(clip, staging)
            final = []
            for path in written:
                final.append(out / path.name)
                os.replace(path, final[-1])
            remove_stale_frame_files(out, {p.name for p in final})
        finally:
            shutil.rmtree(staging, ignore_errors=True)
    except BaseException:
        _remove(missing)
        raise
    return final


def render_command(args: argparse.Namespace, progress: Progress | None = None) -> int:
    """``softrice render`` with parsed ``args``; ``progress`` receives the stage messages."""
    import softrice as sr
    from softrice.raster import validate_size

    check_combinations(args)
    kwargs = render_kwargs(args)
    try:  # what render() would refuse, refused before any work (the frame's memory too)
        validate_size(args.width, args.height, args.samples)
    except ValueError as e:
        raise UsageError(str(e)) from None
    say = progress or _silent
    say(f"loading scene {args.scene}")
    scene = _load(args.scene, args.seed)
    check_output(args.out)  # before any work: fail fast, touch nothing
    from softrice import warmup

    compiled_first = warmup.compile_first(scene, args.width, args.height, kwargs, say)
    clip = None
    if args.frames > 1:
        try:
            path = sr.motion.scene_path(scene, args.path, args.frames)
        except ValueError as e:
            raise UsageError(str(e)) from None
        clip = sr.render_path(scene, path, args.width, args.height, progress=say,
                              keep_frames=False, **kwargs)  # fmt: skip
        frame = clip.frames[0]
    else:
        frame = sr.render(scene, args.width, args.height, progress=say, **kwargs)
    say(f"writing PNGs to {args.out}")
    sr.images.release_free_memory()
    try:
        paths = save(frame, args.out, clip)
    except OSError as e:
        raise ValueError(f"could not write to {args.out!r} ({e.strerror or e}); nothing was "
                         "left there: free some space or choose another --out") from e  # fmt: skip
    stages = ", ".join(f"{k} {v * 1000:.0f} ms" for k, v in frame.timings.items())
    notice = CompileNotice.active
    if notice is not None and notice.shown and not compiled_first:  # else compiled before
        stages += " (including the kernels' compilation)"
    if progress is not None:
        progress.finish(f"done: {stages}")
    out = Path(args.out).resolve()
    print(f"wrote {len(paths)} files to {out}/:")
    print("  " + " ".join(p.name for p in paths))
    print(f"the image: {out / 'image.png'}; every buffer: {out / 'contact_sheet.png'}")
    if clip is not None:
        print(f"the moving camera: {out / 'index.html'} ({out / 'animation.gif'})")
    return 0


def _scenes() -> int:
    from softrice.scenes import builtin_scenes

    scenes = builtin_scenes()
    width = max(map(len, scenes))
    for name, description in scenes.items():
        print(f"{name:<{width}}  {description}")
    return 0


# ---------------------------------------------------------------------------------------------
# lessons


def lessons_dir() -> Path:
    """The lessons folder next to the package (it is part of the source checkout)."""
    import softrice

    return Path(softrice.__file__).resolve().parent.parent / "lessons"


def lesson_files() -> dict[int, Path]:
    """Lesson number -> file, for every ``lessons/NN_*.py``; ValueError if there are none."""
    folder = lessons_dir()
    files = sorted(folder.glob("[0-9][0-9]_*.py")) if folder.is_dir() else []
    if not files:
        raise ValueError(
            f"no lessons found in {folder}: the lessons ship with the source, not with an "
            "installed package; clone the softrice repository and `pip install -e .` in it"
        )
    return {int(p.stem[:2]): p for p in files}


def lesson_summary(path: Path) -> str:
    """The first line of a lesson's docstring without its "Lesson NN --" prefix (read
    without importing the lesson)."""
    text = path.read_text(encoding="utf-8")
    titles = [line[4:] for line in text.splitlines()[:5] if line.startswith("# # ")]
    doc = titles[0] if titles else ast.get_docstring(ast.parse(text)) or ""  # notebook or script
    first = doc.strip().split("\n")[0]
    head, sep, rest = first.replace(" — ", " -- ").partition(" -- ")
    return rest if sep and head.lower().startswith("lesson") else first


def _lessons(number: str | None, lesson_args: list[str]) -> int:
    files = lesson_files()
    if number is None:
        width = max(len(p.stem[3:]) for p in files.values())
        for n, path in files.items():
            print(f"{n:02d}  {path.stem[3:]:<{width}}  {lesson_summary(path)}")
        print("\nrun one: softrice lessons N [--no-pause] [--small] [--width W --height H] "
              "(pictures go to lessons-out/NN_name/)")  # fmt: skip
        return 0
    try:
        n = int(number)
    except ValueError:
        raise UsageError(f"lesson number must be a whole number, got {number!r}: "
                         "`softrice lessons` lists them") from None  # fmt: skip
    if n not in files:
        valid = ", ".join(f"{k}" for k in files)
        raise UsageError(f"there is no lesson {number}: choose one of {valid}")
    folder = str(files[n].parent)
    if folder not in sys.path:
        sys.path.insert(0, folder)  # the lessons import their shared _runtime module
    import runpy  # a lesson is a notebook script: run it as `python lessons/NN_name.py` would

    saved, sys.argv = sys.argv, [str(files[n]), *lesson_args]
    try:
        runpy.run_path(str(files[n]), run_name="__main__")
    finally:
        sys.argv = saved
    return 0


# ---------------------------------------------------------------------------------------------


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``softrice`` console script; returns the exit status.

    Called as the program (``argv`` None: the console script, ``python -m
    softrice.tools.cli``) it ends with :func:`gc.freeze`: the process exits next, and the
    interpreter's last garbage collections would walk every object Numba and llvmlite made
    for nothing (~0.3-0.7 s of a cached render's exit: ``python benchmarks/startup.py
    --only-extras --exit``). ``atexit`` handlers still run and objects without reference
    cycles are still freed by reference counting, but garbage in reference cycles is then
    never collected: its ``__del__`` methods and weakref callbacks do not run. The PNGs
    are written and closed before (``images.atomic_write``), so none waits on a finaliser.
    """
    status = run(sys.argv[1:] if argv is None else argv)
    if argv is None:
        gc.freeze()
    return status


def run(argv: list[str]) -> int:
    """The command line ``argv`` (without the program name); returns the exit status."""
    try:
        args = parse(argv)
        if args.command == "render":
            progress = None if args.quiet else Progress()
            try:
                if args.quiet:
                    return render_command(args, progress)
                with CompileNotice():
                    return render_command(args, progress)
            finally:
                if progress is not None:
                    progress.close()
        if args.command == "lessons":
            return _lessons(args.number, args.lesson_args)
        if args.command == "tradeoff":
            from softrice import tradeoff

            return tradeoff.run_cli(args)
        return _scenes()
    except UsageError as e:
        print(f"softrice: error: {e}", file=sys.stderr)
        return EXIT_USAGE
    except (ValueError, OSError) as e:
        print(f"softrice: error: {e}", file=sys.stderr)
        return EXIT_FAILED
    except KeyboardInterrupt:
        print("softrice: interrupted", file=sys.stderr)
        return 130
    except SystemExit as e:  # argparse's errors and --help (their message is printed)
        return e.code if isinstance(e.code, int) else EXIT_FAILED


if __name__ == "__main__":
    sys.exit(main())
