"""The lessons' figures, on matplotlib: image grids, pixel grids, line charts, light-space boxes.

Every function returns a ``matplotlib.figure.Figure`` that ``L.show`` saves as a small PNG
(about 100 dpi) and closes. Image arrays are NumPy ``(H, W)`` (drawn with a colour map and,
if asked, a colour bar) or ``(H, W, 3)`` float RGB in [0, 1] (drawn as they are).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import matplotlib

matplotlib.use("Agg")  # figures are saved as PNG (and shown from the PNG in a notebook)
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from softrice import images  # noqa: E402

DPI = 100
BACKGROUND = tuple(float(v) for v in images.BACKGROUND)
PANEL_WIDTH = 3.2  # inches of one image panel (320 PNG pixels)


def _panel_height(image: np.ndarray) -> float:
    h, w = image.shape[:2]
    return PANEL_WIDTH * h / w


def grid(
    panels: Mapping[str, np.ndarray],
    columns: int | None = None,
    cmap: str = "inferno",
    vmin: float | None = None,
    vmax: float | None = None,
    colorbar: str | Mapping[str, str] | None = None,
    title: str | None = None,
    legend: Mapping[str, object] | None = None,
):
    """Images side by side (``columns`` per row), each titled by its key.

    Grey-scale ``(H, W)`` panels share ``cmap`` and the range ``vmin..vmax`` (each panel's own
    range if None); ``colorbar`` is the colour bar's label (one bar for the whole figure), or
    a mapping panel name -> label for one bar beside each of those panels (panels whose values
    have different units or ranges).
    ``legend`` (label -> colour) names colours in a row of swatches below; a "no surface"
    swatch is added when a grey-scale panel has NaN pixels.
    """
    items = list(panels.items())
    columns = columns or len(items)
    rows = -(-len(items) // columns)
    first = np.asarray(items[0][1])
    legend = dict(legend or {})
    if any(np.asarray(v).ndim == 2 and np.isnan(np.asarray(v, float)).any() for _, v in items):
        legend.setdefault("no surface", BACKGROUND)
    height = (_panel_height(first) + 0.35) * rows + (0.3 if title else 0) + (0.3 if legend else 0)
    fig, axes = plt.subplots(
        rows, columns, squeeze=False, dpi=DPI, figsize=(PANEL_WIDTH * columns, height)
    )
    shown = None
    colours = plt.get_cmap(cmap).with_extremes(bad=BACKGROUND)  # NaN: no surface
    each = colorbar if isinstance(colorbar, Mapping) else {}
    for ax, (name, image) in zip(axes.flat, items, strict=False):
        image = np.asarray(image)
        if image.ndim == 2:
            shown = ax.imshow(image, cmap=colours, vmin=vmin, vmax=vmax, interpolation="nearest")
            if name in each:
                bar = fig.colorbar(shown, ax=ax, shrink=0.8, pad=0.02)
                bar.set_label(each[name], fontsize=8)
                bar.ax.tick_params(labelsize=7)
        else:
            ax.imshow(np.clip(np.nan_to_num(image), 0.0, 1.0), interpolation="nearest")
        ax.set_title(name, fontsize=9)
        _frame(ax)
    for ax in list(axes.flat)[len(items) :]:
        ax.set_axis_off()
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout(pad=0.3, rect=(0, 0.3 / height if legend else 0, 1, 1))
    if legend:
        swatches(fig, legend)
    if isinstance(colorbar, str) and shown is not None:
        fig.colorbar(shown, ax=axes.ravel().tolist(), shrink=0.8, label=colorbar)
    return fig


def _frame(ax) -> None:
    """A thin grey frame around an image panel and no ticks (a white image on a white page)."""
    ax.set_xticks([])
    ax.set_yticks([])
    for spine in ax.spines.values():
        spine.set_edgecolor("0.6")
        spine.set_linewidth(0.6)


def swatches(fig, colours: Mapping[str, object], columns: int | None = None, **kw) -> None:
    """A legend of named colour swatches (label -> matplotlib colour) below ``fig``'s panels."""
    from matplotlib.patches import Patch

    handles = [Patch(facecolor=c, edgecolor="0.4", label=k) for k, c in colours.items()]
    fig.legend(handles=handles, loc="lower center", ncol=columns or len(handles), fontsize=8,
               frameon=False, **kw)  # fmt: skip


def chart(
    x,
    series: Mapping[str, Sequence[float]],
    xlabel: str,
    ylabel: str,
    title: str | None = None,
    logx: bool = False,
    logy: bool = False,
    marker: str | None = "o",
    size: tuple[float, float] = (5.6, 3.4),
):
    """Line chart of ``series`` (label -> y values) against ``x``, with a legend."""
    fig, ax = plt.subplots(figsize=size, dpi=DPI)
    for name, y in series.items():
        ax.plot(x, y, marker=marker, markersize=3, label=name)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if logx:
        ax.set_xscale("log")
    if logy:
        ax.set_yscale("log")
    if title:
        ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def pixels(ax, image: np.ndarray, cmap: str = "viridis", vmin=None, vmax=None, title=None):
    """An enlarged pixel grid on ``ax`` in window coordinates: pixel (i, j) covers
    ``[j, j + 1) x [i, i + 1)`` (y down), with a thin line around every pixel."""
    image = np.asarray(image)
    h, w = image.shape[:2]
    kw = {} if image.ndim == 3 else {"cmap": cmap, "vmin": vmin, "vmax": vmax}
    shown = ax.imshow(image, extent=(0, w, h, 0), interpolation="nearest", **kw)
    ax.set_xticks(np.arange(w + 1), minor=True)
    ax.set_yticks(np.arange(h + 1), minor=True)
    ax.grid(which="minor", color="0.5", linewidth=0.4)
    ax.tick_params(which="both", length=0, labelbottom=False, labelleft=False)
    if w <= 48:  # the pixel centres, where coverage is decided
        col, row = np.meshgrid(np.arange(w) + 0.5, np.arange(h) + 0.5)
        ax.scatter(col, row, s=2, c="0.8", edgecolors="k", linewidths=0.2)
    if title:
        ax.set_title(title, fontsize=9)
    return shown


def polygon(ax, xy, colour="white", closed: bool = True, **kw) -> None:
    """Straight segments through the window positions ``xy`` (K, 2) on ``ax``."""
    xy = np.asarray(xy, dtype=np.float64)
    if closed:
        xy = np.vstack([xy, xy[:1]])
    ax.plot(xy[:, 0], xy[:, 1], color=colour, linewidth=kw.pop("linewidth", 1.5), **kw)


def panels(n: int, image_shape: tuple[int, int], columns: int | None = None, dpi: int = DPI):
    """An empty figure of ``n`` axes sized for images of ``image_shape`` (H, W), saved at
    ``dpi`` (raise it for enlarged pixel grids, whose thin lines vanish at 100 dpi)."""
    columns = columns or n
    rows = -(-n // columns)
    h, w = image_shape
    size = (PANEL_WIDTH * columns, (PANEL_WIDTH * h / w + 0.4) * rows)
    fig, axes = plt.subplots(rows, columns, squeeze=False, dpi=dpi, figsize=size)
    return fig, list(axes.flat)


def key(ax, colours: Mapping[str, object]) -> None:
    """Named colour swatches (label -> colour) in a row under the axes ``ax``."""
    from matplotlib.patches import Patch

    handles = [Patch(facecolor=c, edgecolor="0.4", label=k) for k, c in colours.items()]
    ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.01), fontsize=7,
              ncol=len(handles), frameon=False, handlelength=1.2, columnspacing=0.8)  # fmt: skip


def boxes(ax, rects: Sequence[tuple[np.ndarray, np.ndarray]], colours, labels=None, fill=0.15):
    """Axis-aligned light-space boxes ``(lo, hi)`` (x and y used) drawn on ``ax``."""
    from matplotlib.colors import to_rgba
    from matplotlib.patches import Rectangle

    for k, (lo, hi) in enumerate(rects):
        colour = colours[k % len(colours)]
        face = to_rgba(colour, fill)
        label = None if labels is None else labels[k]
        size = (hi[0] - lo[0], hi[1] - lo[1])
        ax.add_patch(Rectangle((lo[0], lo[1]), *size, facecolor=face, edgecolor=colour,
                               linewidth=1.5, label=label))  # fmt: skip


def finish(fig, title: str | None = None):
    """Tight layout (and a title) for a figure built with :func:`panels`."""
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout(pad=0.4)
    return fig


def crop(image: np.ndarray, centre: tuple[int, int], size: tuple[int, int]) -> np.ndarray:
    """The ``size`` (rows, cols) window of ``image`` around ``centre`` (row, col), clamped."""
    h, w = image.shape[:2]
    rows, cols = min(size[0], h), min(size[1], w)
    r0 = int(np.clip(centre[0] - rows // 2, 0, h - rows))
    c0 = int(np.clip(centre[1] - cols // 2, 0, w - cols))
    return image[r0 : r0 + rows, c0 : c0 + cols]


def dilate(mask: np.ndarray, r: int) -> np.ndarray:
    """``mask`` grown by ``r`` pixels (a square), so that single marked pixels show."""
    mask = np.asarray(mask, bool)
    padded = np.pad(mask, r)
    out = np.zeros_like(mask)
    h, w = mask.shape
    for di in range(2 * r + 1):
        for dj in range(2 * r + 1):
            out |= padded[di : di + h, dj : dj + w]
    return out
