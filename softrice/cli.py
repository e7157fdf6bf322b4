"""The ``softrice`` command line: ``softrice render`` and ``softrice scenes``.

    softrice render                         # the sushi bar at 1280x720 into ./softrice-out
    softrice render box-on-plane --out out/ --width 640 --height 360
    softrice render my_scene.toml           # a TOML scene file, or any mesh file trimesh reads
    softrice scenes                         # list the built-in scenes

Errors (a bad option, a missing scene file, an unwritable folder) print one line naming
the problem and exit with status 2 (usage) or 1 (anything else); nothing is half-written.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

DEFAULT_OUT = "softrice-out"


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a number >= 1, got {value}")
    return value


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="softrice",
        description="A software rasterizer and teaching kit for real-time shadows.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    render = sub.add_parser(
        "render",
        help="render a scene and write its image and buffers as PNG",
        description=(
            "Render a scene from its camera and write the image and every intermediate "
            "buffer (depth, normals, albedo, triangle ids, ...) as PNG files, a contact "
            "sheet of them all and frame.json with the settings and timings."
        ),
    )
    render.add_argument(
        "scene",
        nargs="?",
        default="sushi-bar",
        help="a built-in scene name (see `softrice scenes`), a TOML scene file or a mesh "
        "file (default: sushi-bar)",
    )
    render.add_argument(
        "--out", default=DEFAULT_OUT, help=f"output folder (default: {DEFAULT_OUT})"
    )
    render.add_argument("--width", type=_positive_int, default=1280, help="pixels (1280)")
    render.add_argument("--height", type=_positive_int, default=720, help="pixels (720)")
    render.add_argument(
        "--samples",
        type=int,
        choices=(1, 2, 4, 8),
        default=1,
        help="MSAA samples per pixel of the camera view (1)",
    )
    shadows = render.add_argument_group("shadows (cascaded shadow maps)")
    shadows.add_argument(
        "--partition",
        choices=("pssm", "sdsm", "sheared-sdsm"),
        default="sdsm",
        help="how the view depth range is split into cascades and each light frustum "
        "fitted: PSSM fits the view-frustum slice, SDSM the visible samples (sdsm)",
    )
    shadows.add_argument("--cascades", type=_positive_int, default=4, help="1..8 (4)")
    shadows.add_argument(
        "--shadow-size", type=_positive_int, default=1024, help="texels per map side (1024)"
    )
    shadows.add_argument(
        "--shadow-filter",
        choices=("none", "hard", "pcf", "vsm", "msm", "msm16"),
        default="pcf",
        help="hard depth comparison, percentage-closer filtering, variance or moment "
        "shadow maps (msm16: 16-bit moments), or no shadows (pcf)",
    )
    shadows.add_argument(
        "--shadow-msaa",
        type=int,
        choices=(1, 4, 8),
        default=1,
        help="samples per shadow-map texel, averaged as moments (vsm/msm only) (1)",
    )
    shadows.add_argument(
        "--shadow-blur",
        type=float,
        default=1.0,
        help="Gaussian blur of the moment maps, sigma in texels (vsm/msm only) (1.0)",
    )
    shadows.add_argument(
        "--blend", type=float, default=0.0, help="fade band between cascades, 0..0.5 (0)"
    )
    shadows.add_argument(
        "--stabilize", action="store_true", help="PSSM: bounding spheres snapped to texels"
    )
    render.add_argument("--seed", type=int, default=0, help="seed of the built-in scene (0)")
    render.add_argument(
        "--threads", type=_positive_int, default=None, help="Numba threads (default: all)"
    )
    sub.add_parser("scenes", help="list the built-in scenes")
    return parser


def _load(scene: str, seed: int):
    from softrice.scene import load_scene
    from softrice.scenes import builtin_scene, builtin_scenes

    if scene in builtin_scenes():
        return builtin_scene(scene, seed=seed)
    if Path(scene).suffix or Path(scene).exists():
        return load_scene(scene)
    names = ", ".join(builtin_scenes())
    raise ValueError(f"unknown scene {scene!r}: give a file path or one of: {names}")


def _render(args: argparse.Namespace) -> int:
    import softrice as sr
    from softrice.pipeline import prepare_output_dir

    t0 = time.perf_counter()
    scene = _load(args.scene, args.seed)
    prepare_output_dir(args.out)  # fail before rendering when the folder is unusable
    _say(f"rendering {scene.name or args.scene} ({scene.merged().triangle_count:,} triangles) "
         f"at {args.width}x{args.height} ...")  # fmt: skip
    frame = sr.render(
        scene, args.width, args.height, samples=args.samples, seed=args.seed,
        threads=args.threads, partition=args.partition, cascades=args.cascades,
        shadow_size=args.shadow_size, blend=args.blend, stabilize=args.stabilize,
        shadow_filter=None if args.shadow_filter == "none" else args.shadow_filter,
        shadow_msaa=args.shadow_msaa, shadow_blur=args.shadow_blur,
    )  # fmt: skip
    stages = ", ".join(f"{k} {v * 1000:.0f} ms" for k, v in frame.timings.items())
    _say(f"done: {stages}")
    paths = frame.save(args.out)
    print(f"wrote {len(paths)} files to {Path(args.out).resolve()}:")
    for path in paths:
        print(f"  {path.name}")
    _say(f"total {time.perf_counter() - t0:.1f} s")
    return 0


def _scenes() -> int:
    from softrice.scenes import builtin_scenes

    scenes = builtin_scenes()
    width = max(map(len, scenes))
    for name, description in scenes.items():
        print(f"{name:<{width}}  {description}")
    return 0


def _say(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``softrice`` console script; returns the exit status."""
    args = _parser().parse_args(argv)
    try:
        if args.command == "render":
            return _render(args)
        return _scenes()
    except (ValueError, FileNotFoundError, PermissionError) as e:
        print(f"softrice: error: {e}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("softrice: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
