"""What every notebook lesson shares: its size, its output folder, and showing a step's image.

A lesson is a jupytext "percent" script (``# %%`` code cells, ``# %% [markdown]`` prose
cells). Its first code cell is one line::

    L = start("05_pssm", width=640, height=360)

and each step ends in ``L.show(picture, "name")``. The same file then works three ways:

* ``python lessons/05_pssm.py`` (or ``softrice lessons 5``): each step's prose is printed,
  its image written to ``lessons-out/05_pssm/stepNN_name.png``, and the lesson waits for
  Enter between steps when standard input is a terminal;
* ``--no-pause`` runs straight through; ``--small`` (or ``SOFTRICE_LESSONS_SMALL=1``) runs at
  the small size the tests and CI use; ``--width/--height``, ``--out DIR`` (the images then
  go to ``DIR/05_pssm/``) and ``--seed``;
  ``--key-images`` also writes the key image into ``lessons/images/`` (how the committed key
  images are made);
* opened in Jupyter or VS Code as a notebook: the images are shown inline, nothing pauses.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import numpy as np

from softrice import images

HERE = Path(__file__).resolve().parent
KEY_IMAGES = HERE / "images"
SMALL = (160, 90)


def _in_notebook() -> bool:
    return "ipykernel" in sys.modules


def _markdown_cells(path: Path) -> list[tuple[int, str]]:
    """(first line number, text) of each ``# %% [markdown]`` cell of the lesson file."""
    cells: list[tuple[int, str]] = []
    lines = path.read_text(encoding="utf-8").splitlines()
    k = 0
    while k < len(lines):
        if lines[k].startswith("# %% [markdown]"):
            start, body = k + 1, []
            k += 1
            while k < len(lines) and not lines[k].startswith("# %%"):
                body.append(lines[k][2:] if lines[k].startswith("# ") else lines[k].lstrip("#"))
                k += 1
            cells.append((start, "\n".join(body).strip()))
        else:
            k += 1
    return cells


class Lesson:
    """One run of a lesson: its size and output folder, and :meth:`show` for each step."""

    def __init__(self, path: Path, args: argparse.Namespace, walk: bool):
        self.path = path
        self.name = path.stem
        self.width, self.height = args.width, args.height
        self.small = args.small
        self.seed = args.seed
        self.out = (Path("lessons-out") if args.out is None else args.out) / self.name
        self.pause_enabled = not args.no_pause
        self.key_images = args.key_images
        self.walk = walk  # print the prose (a terminal run, not a notebook)
        self.steps = 0
        self.written: list[Path] = []
        self._prose = _markdown_cells(path) if walk else []

    def say(self, text: str) -> None:
        """Print a measured number or a short line of the lesson (after the step's prose)."""
        if self.walk:
            self._print_prose_up_to(sys._getframe(1).f_lineno)
        print(text, flush=True)

    def _print_prose_up_to(self, line: int) -> None:
        while self._prose and self._prose[0][0] < line:
            print("\n" + self._prose.pop(0)[1], flush=True)

    def show(self, picture, name: str, key: bool = False) -> Path:
        """End a step: write ``picture`` (a matplotlib Figure or an image array) as
        ``stepNN_name.png``, show it (notebook) or print the step's prose and pause (terminal).
        ``key=True`` marks the lesson's key image, also written to ``lessons/images/`` with
        ``--key-images``."""
        self.steps += 1
        if self.walk:
            self._print_prose_up_to(sys._getframe(1).f_lineno)
        path = self.out / f"step{self.steps:02d}_{name}.png"
        targets = [path]
        if key and self.key_images:
            targets.append(KEY_IMAGES / f"{self.name}.png")
        for target in targets:
            save(picture, target)
        self.written.append(path)
        if _in_notebook():
            from IPython.display import Image, display

            display(Image(filename=str(path)))
        else:
            print(f"  wrote {path}", flush=True)
        self.pause()
        return path

    def pause(self) -> bool:
        """Wait for Enter if pausing is on and stdin is a terminal; True if it waited."""
        if not self.walk or not self.pause_enabled or sys.stdin is None:
            return False
        if not sys.stdin.isatty():
            return False
        try:
            input("  [Enter: next step, Ctrl-C: stop] ")
        except EOFError:
            pass
        return True


def save(picture, path: Path) -> Path:
    """Write a matplotlib Figure (closed afterwards) or an image array as a PNG."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if isinstance(picture, np.ndarray):
        return images.write_png(path, picture)
    import matplotlib.pyplot as plt

    picture.savefig(path, dpi=picture.dpi)
    plt.close(picture)
    return path


def start(name: str, width: int = 640, height: int = 360, small=SMALL, argv=None) -> Lesson:
    """The :class:`Lesson` ``name`` (the file stem, e.g. ``"05_pssm"``; a notebook has no
    ``__file__``): its default size, its ``small`` size (tests, CI), and the command line
    ``argv`` (``sys.argv[1:]`` if None; ignored in a notebook)."""
    path = Path(name) if name.endswith(".py") else HERE / f"{name}.py"
    p = argparse.ArgumentParser(prog=f"lessons/{path.name}")
    p.add_argument("--no-pause", action="store_true", help="do not wait for Enter")
    p.add_argument("--small", action="store_true", help=f"run at {small[0]} x {small[1]}")
    p.add_argument("--width", type=int, default=None, help=f"pixels ({width})")
    p.add_argument("--height", type=int, default=None, help=f"pixels ({height})")
    p.add_argument(
        "--out",
        type=Path,
        default=None,
        help="output folder (lessons-out); images go to OUT/NN_name/",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of anything random (0)")
    p.add_argument(
        "--key-images", action="store_true", help="also write lessons/images/NN_name.png"
    )
    notebook = _in_notebook()
    args = p.parse_args([] if notebook and argv is None else argv)
    args.small = args.small or os.environ.get("SOFTRICE_LESSONS_SMALL", "") not in ("", "0")
    default = small if args.small else (width, height)
    for k, axis in enumerate(("width", "height")):
        value = getattr(args, axis)
        if value is None:
            setattr(args, axis, default[k])
        elif value < 8:
            p.error(f"--{axis} must be at least 8 pixels, got {value}")
    return Lesson(path.resolve(), args, walk=not notebook)
