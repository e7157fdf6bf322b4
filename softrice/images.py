"""PNG output and false-colour views of the pipeline's buffers.

Every lesson (``lessons/``), ``softrice render`` and ``Frame.save`` turn buffers into pictures
with this module: the visibility buffer's triangle ids, window depth, G-buffer normals and
albedo, coverage counts, cascade indices, error and texel-density heat maps, and contact sheets
that put several of them side by side with a caption each; :func:`legend` draws the key
strip (caption, colour ramp with labelled ticks, swatches) that ``softrice/views.py`` puts
under every buffer view of a frame.

Conventions
-----------
* Images are arrays ``[row, col]`` (row 0 at the top), ``(H, W)`` grey or ``(H, W, 3)`` RGB.
* Every view returns **display values**: float32 ``(..., 3)`` in [0, 1], already in the
  sRGB-encoded space a PNG stores, so ``write_png(path, view)`` shows it as intended. Linear
  radiance such as ``frame.image`` must go through :func:`linear_to_srgb` first
  (:func:`albedo_to_rgb` does that for albedo).
* Pixels without a surface (NaN, the depth clear value, id -1) get a *background* colour
  chosen to stand out from the view's valid pixels (for depth, normals and ids no valid pixel
  can have it; an albedo could); each function documents its default and takes a
  ``background=`` override. :data:`BACKGROUND` is the dark blue used by the depth, albedo and
  id views.
* Float images are encoded to 8 bit by :func:`write_png` as ``floor(clip(x, 0, 1) * 255 + 0.5)``
  (round half up, computed in float64), NaN -> 0.
* ``write_png`` never leaves a half-written file: it writes a temporary file in the target
  folder and renames it over the target (``os.replace``), removing the temporary on any error.

Libraries do the work where they serve: matplotlib supplies the colour maps
(:data:`COLORMAPS`) and the font (DejaVu Sans), Pillow draws the text, zlib compresses. One
piece is written by hand: :func:`write_png`'s PNG encoder (one filter for every row, one
zlib stream), which writes 16-bit RGB and RGBA that Pillow cannot (``benchmarks/views.py``)
and a frame's views in ~40 % of Pillow's CPU time
(``python benchmarks/startup.py --only-extras --png``).
"""

from __future__ import annotations

import contextlib
import functools
import math
import os
import secrets
import struct
import zlib
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike
from PIL import Image, ImageDraw, ImageFont

from softrice import validation

__all__ = [
    "BACKGROUND",
    "COLORMAPS",
    "albedo_to_rgb",
    "colormap",
    "colormaps",
    "contact_sheet",
    "count_to_rgb",
    "depth_to_grey",
    "ids_to_rgb",
    "key_font_size",
    "label",
    "legend",
    "linear_to_srgb",
    "normals_to_rgb",
    "srgb_to_linear",
    "upscale",
    "write_png",
]

#: Dark blue for pixels without a surface (depth, albedo and id views). It is not grey, so it
#: never looks like a depth value, and it is darker than every id colour.
BACKGROUND: tuple[float, float, float] = (0.10, 0.12, 0.30)

_Colour = tuple[float, float, float]

# --------------------------------------------------------------------------------------------
# validation helpers


def _as_float(x: ArrayLike, name: str) -> np.ndarray:
    return validation.real_array(x, name).astype(np.float64, copy=False)


def _as_colour(c: ArrayLike, name: str) -> np.ndarray:
    a = np.asarray(c, dtype=np.float64)
    if a.shape == ():
        a = np.repeat(a, 3)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be 3 finite numbers (RGB in [0, 1]), got {c!r}")
    return np.clip(a, 0.0, 1.0)


def _to_rgb_float(image: ArrayLike, name: str) -> np.ndarray:
    """Any displayable image -> float32 (H, W, 3) in [0, 1] (NaN -> 0)."""
    a = validation.as_array(image, name)
    if a.ndim == 3 and a.shape[2] == 1:
        a = a[:, :, 0]
    if not (a.ndim == 2 or (a.ndim == 3 and a.shape[2] == 3)) or a.size == 0:
        raise ValueError(
            f"{name} must have shape (H, W), (H, W, 1) or (H, W, 3) with H, W >= 1, got {a.shape}"
        )
    if a.dtype == np.bool_:
        f = a.astype(np.float32)
    elif a.dtype == np.uint8:
        f = a.astype(np.float32) / 255.0
    elif a.dtype == np.uint16:
        f = a.astype(np.float32) / 65535.0
    elif np.issubdtype(a.dtype, np.floating):
        f = np.nan_to_num(a.astype(np.float32), nan=0.0, posinf=1.0, neginf=0.0)
        f = np.clip(f, 0.0, 1.0)
    else:
        raise ValueError(
            f"{name} must be float (values in [0, 1]), uint8, uint16 or bool, got dtype {a.dtype}"
        )
    if f.ndim == 2:
        f = np.repeat(f[:, :, None], 3, axis=2)
    return np.ascontiguousarray(f, dtype=np.float32)


# --------------------------------------------------------------------------------------------
# PNG output


#: zlib level of every PNG: 3 is ~2x faster than zlib's default 6 for ~30 % larger files
#: (``python benchmarks/startup.py --only-extras --png``); with one zlib build the same image
#: gives the same bytes (another zlib version may compress differently).
PNG_COMPRESS_LEVEL = 3

#: Elements :func:`_encode_float` and :func:`depth_to_grey` convert at a time: a float64
#: scratch of 512 kB whatever the image's size.
_ENCODE_BLOCK = 1 << 16


def _encode_float(a: np.ndarray) -> np.ndarray:
    """[0, 1] floats -> uint8, round half up: floor(clip(x, 0, 1) * 255 + 0.5); NaN -> 0.

    In float64, a block of rows at a time, so a large image needs no float64 copy of itself.
    ``x * 255 + 0.5`` clamped to [0.5, 255.5] is the same number as ``clip(x, 0, 1) * 255 +
    0.5``, and the cast to uint8 truncates, which is the floor of a positive number.
    """
    out = np.empty(a.shape, np.uint8)
    rows = max(1, _ENCODE_BLOCK // max(1, a[0].size))
    x = np.empty((min(rows, a.shape[0]), *a.shape[1:]), np.float64)
    for r in range(0, a.shape[0], rows):
        y = x[: min(rows, a.shape[0] - r)]
        np.multiply(a[r : r + rows], 255.0, out=y, dtype=np.float64)  # exact for float32 input
        y += 0.5
        np.fmax(y, 0.5, out=y)  # fmax turns NaN into 0.5, which encodes as 0
        np.fmin(y, 255.5, out=y)
        out[r : r + rows] = y
    return out


def _png_chunk(kind: bytes, data: bytes) -> bytes:
    crc = zlib.crc32(data, zlib.crc32(kind)) & 0xFFFFFFFF
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", crc)


#: PNG colour type by channel count: grey, RGB, RGBA (PNG spec, ISO/IEC 15948, 11.2.2).
_PNG_COLOUR_TYPE = {1: 0, 3: 2, 4: 6}


def _png_bytes(data: np.ndarray) -> bytes:
    """An 8- or 16-bit grey, RGB or RGBA PNG of a uint8 or uint16 array.

    The smallest valid file (PNG spec, ISO/IEC 15948): signature, IHDR, one zlib IDAT, IEND,
    every chunk with its CRC-32. Each row is stored with filter 2 ("Up": every byte minus the
    byte above it, modulo 256), which makes smooth images compress far better than raw rows
    and costs one subtraction per byte (Pillow tries all five filters on every row: ~2.5x the
    time for ~5 % smaller files of a frame's views, ``python benchmarks/startup.py --only-extras
    --png``).
    zlib releases the GIL, so PNGs written from several threads are compressed in parallel.
    """
    h, w = data.shape[:2]
    c = 1 if data.ndim == 2 else data.shape[2]
    bits = 8 * data.dtype.itemsize
    raw = (data.astype(">u2") if bits == 16 else data).view(np.uint8).reshape(h, w * c * bits // 8)
    rows = np.empty((h, 1 + raw.shape[1]), np.uint8)
    rows[:, 0] = 2  # filter byte 2 (Up) per row; the row above the first is zero
    rows[0, 1:] = raw[0]
    np.subtract(raw[1:], raw[:-1], out=rows[1:, 1:])  # uint8: modulo 256
    header = struct.pack(">IIBBBBB", w, h, bits, _PNG_COLOUR_TYPE[c], 0, 0, 0)
    return (
        b"\x89PNG\r\n\x1a\n"
        + _png_chunk(b"IHDR", header)
        + _png_chunk(b"IDAT", zlib.compress(rows, PNG_COMPRESS_LEVEL))
        + _png_chunk(b"IEND", b"")
    )


def _write_png_file(path: str, data: np.ndarray) -> None:
    with open(path, "wb") as f:
        f.write(_png_bytes(data))


def release_free_memory() -> bool:
    """Hand the heap's free pages back to the OS (glibc's ``malloc_trim``): the temporaries
    of the render's stages, freed but kept by the allocator, then do not add to the peak of
    writing the PNGs (~60 MB of the default render, ``python benchmarks/startup.py``). False
    where there is no glibc.

    Examples
    --------
    >>> isinstance(release_free_memory(), bool)
    True
    """
    import ctypes

    try:
        return bool(ctypes.CDLL("libc.so.6").malloc_trim(0))
    except (OSError, AttributeError):  # not glibc (macOS, Windows, musl)
        return False


#: Arrays up to this size come from the heap (and are reused) instead of fresh mappings.
REUSE_LIMIT = 256 << 20


def reuse_freed_memory(limit: int = REUSE_LIMIT) -> bool:
    """Let glibc serve allocations up to ``limit`` bytes from one heap and keep freed ones
    there (``mallopt`` ``M_MMAP_THRESHOLD``, ``M_TRIM_THRESHOLD``, ``M_ARENA_MAX``), so that a
    frame's large temporaries reuse the last frame's pages instead of mapping and
    page-faulting fresh ones.

    glibc maps every array above its (at most 32 MB) threshold anew and zero-fills it on first
    touch; MBVO's summed-area table at 1280x720 is 37 MB. All threads share one arena
    (``M_ARENA_MAX`` 1): with an arena per thread of ``softrice.parallel``'s pool, pages freed
    in one are not reused by another, and a cached ``softrice render`` peaked at 574-610 MB
    instead of 531-557 MB (``/usr/bin/time -f %M``, six runs each; frame times within 5 %).
    :func:`release_free_memory` still hands the pages back when asked. ``import softrice``
    calls this unless the environment sets ``SOFTRICE_MALLOC_REUSE=0`` or glibc's own
    ``MALLOC_MMAP_THRESHOLD_``/``MALLOC_ARENA_MAX``/``GLIBC_TUNABLES``. False where there is
    no glibc (or the call is skipped).

    Examples
    --------
    >>> isinstance(reuse_freed_memory(), bool)
    True
    """
    import ctypes

    keys = (
        "MALLOC_MMAP_THRESHOLD_",
        "MALLOC_TRIM_THRESHOLD_",
        "MALLOC_ARENA_MAX",
        "GLIBC_TUNABLES",
    )
    if os.environ.get("SOFTRICE_MALLOC_REUSE") == "0" or any(k in os.environ for k in keys):
        return False
    try:
        libc = ctypes.CDLL("libc.so.6")
        m_trim_threshold, m_mmap_threshold, m_arena_max = -1, -3, -8  # glibc's malloc.h
        return bool(libc.mallopt(m_mmap_threshold, limit) and libc.mallopt(m_trim_threshold, limit)
                    and libc.mallopt(m_arena_max, 1))  # fmt: skip
    except (OSError, AttributeError):  # not glibc (macOS, Windows, musl)
        return False


def atomic_write(path: str | os.PathLike[str], write: Callable[[Path], object]) -> Path:
    """Create ``path`` through ``write(tmp)`` so that no reader ever sees a partial file.

    ``write`` fills a fresh temporary file in the same folder; it is flushed to disk and
    renamed over ``path`` (``os.replace``), so an existing file is only ever replaced by a
    complete one. On any error the temporary file is removed and the error propagates.

    Parameters
    ----------
    path : str or os.PathLike
        The target; its folder must exist.
    write : callable
        ``write(tmp)`` writes the whole content to the path ``tmp``.

    Returns
    -------
    pathlib.Path
        ``path``.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> target = Path(tempfile.mkdtemp()) / "note.txt"
    >>> atomic_write(target, lambda tmp: tmp.write_text("done")).read_text()
    'done'
    """
    target = Path(path)
    # O_EXCL with mode 0o666 so the new file gets the usual umask-based permissions.
    while True:
        tmp = target.parent / f".{target.name}.{secrets.token_hex(6)}.tmp"
        try:
            os.close(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))
            break
        except FileExistsError:  # pragma: no cover - 48 random bits collided
            continue
    try:
        write(tmp)
        fd = os.open(tmp, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    return target


def write_png(path: str | os.PathLike[str], image: ArrayLike, *, mkdir: bool = False) -> Path:
    """Write ``image`` to the PNG file ``path`` atomically and return the path.

    The file is first written to a temporary file in the same folder and then renamed over
    ``path`` (``os.replace``), so readers never see a partial file and an existing file is
    only replaced by a complete one; on any error the temporary file is removed.

    Parameters
    ----------
    path : str or os.PathLike
        The target, ending in ``.png``.
    image : array_like
        ``(H, W)`` grey, ``(H, W, 3)`` RGB or ``(H, W, 4)`` RGBA, H and W >= 1. Float arrays
        hold display values in [0, 1]; they are clipped (NaN -> 0, +inf -> 1) and encoded to
        8 bit with round half up, ``floor(x * 255 + 0.5)``. uint8 and uint16 arrays are
        written as they are (8- or 16-bit PNG) by the encoder here (filter "Up", one IDAT
        chunk). 16-bit grey reads back exactly with imageio; Pillow reads 16-bit colour back
        as 8 bit.
    mkdir : bool
        Create the folder (and its parents) if it does not exist.

    Returns
    -------
    pathlib.Path
        ``path``.

    Raises
    ------
    ValueError
        Bad shape, dtype or suffix.
    FileNotFoundError
        The folder does not exist and ``mkdir`` is False.

    Examples
    --------
    >>> import tempfile, numpy as np, imageio.v3 as iio
    >>> folder = tempfile.mkdtemp()
    >>> grey16 = np.array([[0, 1, 65535]], np.uint16)
    >>> bool((iio.imread(write_png(f"{folder}/g.png", grey16)) == grey16).all())
    True
    """
    a = validation.as_array(image, "image")
    if not (a.ndim == 2 or (a.ndim == 3 and a.shape[2] in (3, 4))) or 0 in a.shape:
        raise ValueError(
            f"image must have shape (H, W), (H, W, 3) or (H, W, 4) with H, W >= 1, got {a.shape}"
        )
    if np.issubdtype(a.dtype, np.floating):
        data = _encode_float(a)
    elif a.dtype.kind == "u" and a.dtype.itemsize in (1, 2):  # uint16 of either byte order
        data = np.ascontiguousarray(a, dtype=a.dtype.newbyteorder("="))
    else:
        raise ValueError(
            f"image dtype must be float (values in [0, 1]), uint8 or uint16, got {a.dtype}; "
            "convert it, e.g. image.astype(np.float32) / image.max()"
        )

    target = Path(path)
    if target.suffix.lower() != ".png":
        raise ValueError(f"path must end in .png, got {str(path)!r}")
    folder = target.parent
    if mkdir:
        folder.mkdir(parents=True, exist_ok=True)
    elif not folder.is_dir():
        raise FileNotFoundError(
            f"folder {str(folder)!r} for path {str(path)!r} does not exist; "
            "create it or pass mkdir=True"
        )

    atomic_write(target, lambda tmp: _write_png_file(str(tmp), data))
    return target


# --------------------------------------------------------------------------------------------
# sRGB transfer curve (IEC 61966-2-1)


def linear_to_srgb(x: ArrayLike) -> np.ndarray:
    """Encode linear values with the exact piecewise sRGB curve (IEC 61966-2-1).

    ``12.92 x`` for ``x <= 0.0031308``, else ``1.055 x^(1/2.4) - 0.055``. Computed in float64.
    Not clipped: negatives continue the linear segment, values above 1 the power segment.

    Parameters
    ----------
    x : array_like
        Linear values (float or int), any shape; NaN stays NaN.

    Returns
    -------
    numpy.ndarray
        float32, the shape of ``x``: sRGB-encoded values.

    References
    ----------
    IEC 61966-2-1:1999, Multimedia systems - Colour measurement - Default RGB colour space.

    Examples
    --------
    >>> linear_to_srgb([0.0, 0.001, 0.2140, 1.0]).astype(float).round(3).tolist()
    [0.0, 0.013, 0.5, 1.0]
    """
    a = validation.real_array(x, "x")
    out = np.empty(a.shape, np.float32)
    flat, encoded = a.reshape(-1), out.reshape(-1)
    for start in range(0, flat.size, _SRGB_BLOCK):  # float64 a block at a time: less memory
        v = flat[start : start + _SRGB_BLOCK].astype(np.float64)
        power = 1.055 * np.power(np.maximum(v, 0.0031308), 1.0 / 2.4) - 0.055
        encoded[start : start + _SRGB_BLOCK] = np.where(v <= 0.0031308, 12.92 * v, power)
    return out


#: Values ``linear_to_srgb`` encodes at once (its float64 temporaries: 2 MB each).
_SRGB_BLOCK = 1 << 18


def srgb_to_linear(x: ArrayLike) -> np.ndarray:
    """Decode sRGB-encoded values to linear (the inverse of :func:`linear_to_srgb`).

    ``x / 12.92`` for ``x <= 0.04045``, else ``((x + 0.055) / 1.055)^2.4``. Computed in
    float64; not clipped.

    Parameters
    ----------
    x : array_like
        sRGB-encoded values (float or int), any shape; NaN stays NaN.

    Returns
    -------
    numpy.ndarray
        float32, the shape of ``x``: linear values.

    References
    ----------
    IEC 61966-2-1:1999, Multimedia systems - Colour measurement - Default RGB colour space.

    Examples
    --------
    >>> srgb_to_linear([0.0, 0.5, 1.0]).astype(float).round(4).tolist()
    [0.0, 0.214, 1.0]
    """
    v = _as_float(x, "x")
    power = np.power((np.maximum(v, 0.04045) + 0.055) / 1.055, 2.4)
    return np.where(v <= 0.04045, v / 12.92, power).astype(np.float32)


# --------------------------------------------------------------------------------------------
# normalisation shared by the depth and colour-map views


def _range(
    v: np.ndarray, valid: np.ndarray, lo: float | None, hi: float | None
) -> tuple[float, float]:
    for name, bound in (("lo", lo), ("hi", hi)):
        if bound is not None:
            validation.number(bound, name, what="a finite number or None")
    finite = v[valid & np.isfinite(v)]
    if lo is None:
        lo = float(finite.min()) if finite.size else 0.0
    if hi is None:
        hi = float(finite.max()) if finite.size else 1.0
    if lo > hi:
        raise ValueError(f"need lo <= hi, got lo={lo}, hi={hi}")
    return float(lo), float(hi)


def _normalise(v: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """(v - lo) / (hi - lo) clipped to [0, 1]; an empty range maps v == lo to 0.5."""
    with np.errstate(invalid="ignore"):
        if hi > lo:  # in place on one new array: (v - lo) / (hi - lo), clipped
            t = np.subtract(v, lo)
            t /= hi - lo
            return np.clip(t, 0.0, 1.0, out=t)
        return np.where(v < lo, 0.0, np.where(v > hi, 1.0, 0.5))


def _paint(rgb: np.ndarray, empty: np.ndarray, background: ArrayLike, name: str) -> np.ndarray:
    rgb = np.asarray(rgb, dtype=np.float32)
    colour = _as_colour(background, name).astype(np.float32)
    for c in range(3):  # a channel at a time: no (H, W, 3) copy of the mask
        np.copyto(rgb[..., c], colour[c], where=empty)
    return rgb


# --------------------------------------------------------------------------------------------
# buffer views


def depth_to_grey(
    depth: ArrayLike,
    empty: float | None = 1.0,
    lo: float | None = None,
    hi: float | None = None,
    *,
    background: ArrayLike = BACKGROUND,
) -> np.ndarray:
    """Depth buffer -> grey ramp, **near = white, far = black**; float32 ``(..., 3)``.

    The ramp spans ``[lo, hi]``, by default the min and max of the non-empty pixels, so the
    slight spread of perspective window depth (mostly close to 1) is stretched to the full
    ramp; values outside a given range are clipped. A constant depth (``lo == hi``) is mid
    grey 0.5.

    Parameters
    ----------
    depth : array_like
        Window depth (cleared to ``empty=1.0``) or view depth (pass ``empty=None``), any shape.
    empty : float or None
        The clear value; pixels equal to it or not finite (NaN, inf) are empty.
    lo, hi : float or None
        The depths shown white and black.
    background : RGB
        The colour of empty pixels, default :data:`BACKGROUND` (dark blue: never a grey).

    Returns
    -------
    numpy.ndarray
        float32 ``depth.shape + (3,)`` display values.

    Examples
    --------
    >>> depth_to_grey([0.2, 0.6, 1.0])[:, 0].astype(float).round(2).tolist()  # 1.0: empty
    [1.0, 0.0, 0.1]
    """
    a = validation.real_array(depth, "depth")
    flat = a.reshape(-1)
    blocks = [slice(k, k + _ENCODE_BLOCK) for k in range(0, flat.size, _ENCODE_BLOCK)]

    def valid(b: slice) -> np.ndarray:
        ok = np.isfinite(flat[b])
        if empty is not None:  # compared in float64, as the depth's own value
            ok &= flat[b] != np.float64(empty)
        return ok

    if lo is None or hi is None:  # the range of the valid depths, block by block
        lows, highs = [], []
        for b in blocks:
            ok = valid(b)
            if ok.any():
                lows.append(float(flat[b].min(where=ok, initial=np.inf)))
                highs.append(float(flat[b].max(where=ok, initial=-np.inf)))
        lo = (min(lows) if lows else 0.0) if lo is None else lo
        hi = (max(highs) if highs else 1.0) if hi is None else hi
    lo, hi = _range(np.zeros(0), np.zeros(0, bool), lo, hi)  # checks the bounds, lo <= hi
    rgb = np.empty((flat.size, 3), np.float32)
    colour = _as_colour(background, "background").astype(np.float32)
    for b in blocks:
        ok = valid(b)
        if hi > lo:  # 1 - clip((d - lo) / (hi - lo), 0, 1) in float64, a block at a time
            t = np.subtract(flat[b], lo, dtype=np.float64)
            t /= hi - lo
            np.clip(t, 0.0, 1.0, out=t)
        else:
            t = _normalise(np.where(ok, flat[b], lo).astype(np.float64), lo, hi)
        np.subtract(1.0, t, out=t)
        np.logical_not(ok, out=ok)
        for c in range(3):  # a channel at a time: no (n, 3) temporaries
            rgb[b, c] = t
            np.copyto(rgb[b, c], colour[c], where=ok)
    return rgb.reshape(a.shape + (3,))


def normals_to_rgb(normal: ArrayLike, *, background: ArrayLike = (0.0, 0.0, 0.0)) -> np.ndarray:
    """Unit normals ``(H, W, 3)`` -> ``n * 0.5 + 0.5`` as RGB; float32 ``(H, W, 3)``.

    +x is red, +y (up) green, +z blue. Values are clipped to [0, 1], so non-unit input still
    displays.

    Parameters
    ----------
    normal : array_like
        ``(H, W, 3)`` normals; a pixel with any NaN component is empty.
    background : RGB
        The colour of empty pixels, default black, which no unit normal maps to (its darkest
        colour is about 0.21 grey).

    Returns
    -------
    numpy.ndarray
        float32 ``(H, W, 3)`` display values.

    Examples
    --------
    >>> normals_to_rgb([[[0.0, 1.0, 0.0]]]).tolist()  # up: light green
    [[[0.5, 1.0, 0.5]]]
    """
    n = _as_float(normal, "normal")
    validation.shaped(n, "normal", "(H, W, 3)")
    empty = np.isnan(n).any(axis=-1)
    rgb = np.clip(np.nan_to_num(n, nan=0.0) * 0.5 + 0.5, 0.0, 1.0)
    return _paint(rgb, empty, background, "background")


def albedo_to_rgb(albedo: ArrayLike, *, background: ArrayLike = BACKGROUND) -> np.ndarray:
    """Linear albedo ``(H, W, 3)`` -> sRGB-encoded display values; float32 ``(H, W, 3)``.

    Clipped to [0, 1] and encoded with :func:`linear_to_srgb`.

    Parameters
    ----------
    albedo : array_like
        ``(H, W, 3)`` linear reflectance; a pixel with any NaN component is empty.
    background : RGB
        The colour of empty pixels, default :data:`BACKGROUND`.

    Returns
    -------
    numpy.ndarray
        float32 ``(H, W, 3)`` display values.

    Examples
    --------
    >>> albedo_to_rgb([[[0.214, 0.0, 1.0]]]).astype(float).round(2).tolist()
    [[[0.5, 0.0, 1.0]]]
    """
    a = _as_float(albedo, "albedo")
    validation.shaped(a, "albedo", "(H, W, 3)")
    empty = np.isnan(a).any(axis=-1)
    rgb = linear_to_srgb(np.clip(np.nan_to_num(a, nan=0.0), 0.0, 1.0))
    return _paint(rgb, empty, background, "background")


_GOLDEN64 = np.uint64(0x9E3779B97F4A7C15)  # 2^64 / golden ratio


def _splitmix64(u: np.ndarray) -> np.ndarray:
    """The splitmix64 finaliser: a bijective 64-bit integer hash (wrap-around arithmetic)."""
    z = u + _GOLDEN64
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


def _hsv_to_rgb(h: np.ndarray, s: np.ndarray, v: np.ndarray) -> np.ndarray:
    k = np.stack([(5.0 + h * 6.0) % 6.0, (3.0 + h * 6.0) % 6.0, (1.0 + h * 6.0) % 6.0], axis=-1)
    w = np.clip(np.minimum(k, 4.0 - k), 0.0, 1.0)
    return v[..., None] - (v * s)[..., None] * w


def ids_to_rgb(ids: ArrayLike, *, background: ArrayLike = BACKGROUND) -> np.ndarray:
    """Integer id buffer (triangle, mesh; -1 empty) -> hashed colours; float32 ``(..., 3)``.

    For many ids (a frame shows thousands of triangles) no palette has enough colours, so
    each id hashes to one. Deterministic, no RNG state: the hue is the Fibonacci hash
    ``frac(id / golden ratio)`` plus a little jitter, so consecutive ids are at least 80
    degrees of hue apart; saturation (0.55-1), value (0.75-1) and the jitter come from the
    splitmix64 hash of the id. Every id colour is bright. For a handful of categories
    (cascades) a colour-blind-safe palette reads better: ``softrice.views.cascade_to_rgb``.

    Parameters
    ----------
    ids : array_like
        Integer ids of any shape; negative ids are empty.
    background : RGB
        The colour of empty pixels, default :data:`BACKGROUND` (darker than any id colour).

    Returns
    -------
    numpy.ndarray
        float32 ``ids.shape + (3,)`` display values.

    References
    ----------
    Knuth, The Art of Computer Programming, vol. 3, 6.4 (Fibonacci hashing); Steele, Lea and
    Flood, "Fast splittable pseudorandom number generators", OOPSLA 2014 (splitmix64).

    Examples
    --------
    >>> rgb = ids_to_rgb([[0, 1, -1]])
    >>> bool((rgb[0, 0] != rgb[0, 1]).any()), rgb[0, 2].astype(float).round(2).tolist()
    (True, [0.1, 0.12, 0.3])
    """
    a = validation.as_array(ids, "ids")
    if not np.issubdtype(a.dtype, np.integer):
        raise ValueError(f"ids must be an integer array (-1 = empty), got dtype {a.dtype}")
    empty = a < 0
    ids = np.where(empty, 0, a)
    top = int(ids.max()) if ids.size else 0
    if top < 4 * ids.size + 1024:  # ids no larger than the buffer: a table by id, no sort
        present = np.flatnonzero(np.bincount(ids.reshape(-1)))
        table = np.zeros((top + 1, 3))
        table[present] = _id_colours(present.astype(np.uint64))
        rgb = table[ids]
    else:
        ids_unique, inverse = np.unique(ids, return_inverse=True)
        rgb = _id_colours(ids_unique.astype(np.uint64))[inverse.reshape(a.shape)]
    return _paint(rgb, empty, background, "background")


def _id_colours(u: np.ndarray) -> np.ndarray:
    """The colour of each (non-negative) id in ``u``: computed once per distinct id."""
    z = _splitmix64(u)
    scale = 1.0 / 65535.0
    jitter = (z & np.uint64(0xFFFF)).astype(np.float64) * scale - 0.5
    sat = 0.55 + 0.45 * ((z >> np.uint64(16)) & np.uint64(0xFFFF)).astype(np.float64) * scale
    val = 0.75 + 0.25 * ((z >> np.uint64(32)) & np.uint64(0xFFFF)).astype(np.float64) * scale
    hue = ((u * _GOLDEN64) >> np.uint64(11)).astype(np.float64) * 2.0**-53
    hue = (hue + 0.16 * jitter) % 1.0
    return _hsv_to_rgb(hue, sat, val)


#: The colour maps :func:`colormap` accepts: matplotlib's perceptually uniform sequential maps
#: (lightness rises evenly; readable in grey and with the common colour-vision deficiencies;
#: cividis is tuned for them), one diverging map and ``heat``, the name the lessons use for
#: inferno (black -> purple -> red -> yellow -> pale yellow).
COLORMAPS: dict[str, str] = {
    "viridis": "viridis",  # sequential, blue-green-yellow
    "cividis": "cividis",  # sequential, blue-grey-yellow, for colour-vision deficiencies
    "inferno": "inferno",  # sequential, black-red-yellow
    "magma": "magma",  # sequential, black-purple-peach
    "plasma": "plasma",  # sequential, blue-purple-yellow
    "heat": "inferno",  # the lessons' name for a black-to-bright heat map
    "coolwarm": "coolwarm",  # diverging (Moreland), blue - light grey - red
}


def colormaps() -> list[str]:
    """Names accepted by :func:`colormap`.

    Returns
    -------
    list of str
        The keys of :data:`COLORMAPS`.

    Examples
    --------
    >>> "viridis" in colormaps() and "coolwarm" in colormaps()
    True
    """
    return list(COLORMAPS)


def colormap(
    values: ArrayLike,
    name: str = "viridis",
    lo: float | None = None,
    hi: float | None = None,
    *,
    background: ArrayLike = (0.5, 0.5, 0.5),
) -> np.ndarray:
    """Scalar buffer -> colour-mapped RGB with a matplotlib colour map; float32 ``(..., 3)``.

    Values are normalised over ``[lo, hi]`` (default: min and max of the finite values; values
    outside are clipped, +inf maps to the top, -inf to the bottom; a constant image maps to
    the middle) and looked up in matplotlib's 256-entry table of the map.

    Parameters
    ----------
    values : array_like
        Real-valued buffer of any shape; NaN marks pixels without a value.
    name : str
        One of :func:`colormaps`: ``"viridis"``, ``"cividis"``, ``"inferno"``, ``"magma"``,
        ``"plasma"`` (sequential, dark = low), ``"heat"`` (inferno) or ``"coolwarm"``
        (diverging, light grey at the centre: give ``lo = -hi`` for signed errors).
    lo, hi : float or None
        The values mapped to the bottom and the top of the map.
    background : RGB
        The colour of NaN pixels; the default mid grey 0.5 is not in viridis, inferno, magma,
        plasma or coolwarm (cividis passes close to it: choose another background there).

    Returns
    -------
    numpy.ndarray
        float32 ``values.shape + (3,)`` display values in [0, 1].

    References
    ----------
    Smith and van der Walt, "A Better Default Colormap for Matplotlib", SciPy 2015 (viridis,
    inferno, magma, plasma); Nunez, Anderton and Renslow, "Optimizing colormaps with
    consideration for color vision deficiency", PLOS ONE 13(7), 2018 (cividis); Moreland,
    "Diverging Color Maps for Scientific Visualization", ISVC 2009 (coolwarm).

    Examples
    --------
    >>> rgb = colormap([0.0, 1.0, float("nan")], "viridis")
    >>> rgb.shape, bool(rgb[1].sum() > rgb[0].sum()), rgb[2].tolist()
    ((3, 3), True, [0.5, 0.5, 0.5])
    """
    if name not in COLORMAPS:
        raise ValueError(f"name must be one of {colormaps()}, got {name!r}")
    v = _as_float(values, "values")
    nan = np.isnan(v)
    lo, hi = _range(v, ~nan, lo, hi)
    t = _normalise(np.where(nan, lo, v), lo, hi)
    import matplotlib  # imported when first used: `import softrice` stays quick

    rgb = matplotlib.colormaps[COLORMAPS[name]](t)[..., :3]
    return _paint(rgb, nan, background, "background")


_COUNT_COLOURS = np.array(
    [
        [0.0, 0.0, 0.0],  # 0: not covered, black
        [0.7, 0.7, 0.7],  # 1: covered once, grey
        [1.0, 0.15, 0.1],  # 2: covered twice, red
        [1.0, 0.6, 0.0],  # 3: orange
        [1.0, 1.0, 0.2],  # 4 and more: yellow
    ]
)


def count_to_rgb(counts: ArrayLike) -> np.ndarray:
    """Coverage counts -> 0 black, 1 grey, 2 red, 3 orange, 4+ yellow; float32 ``(..., 3)``.

    Shows at a glance where a fill rule or MSAA covers a pixel twice (cracks are black, double
    coverage is red).

    Parameters
    ----------
    counts : array_like
        Non-negative integer (or bool) counts of any shape.

    Returns
    -------
    numpy.ndarray
        float32 ``counts.shape + (3,)`` display values.

    Examples
    --------
    >>> count_to_rgb([0, 2]).tolist()[0]  # a crack: black
    [0.0, 0.0, 0.0]
    """
    c = validation.as_array(counts, "counts")
    if not (np.issubdtype(c.dtype, np.integer) or c.dtype == np.bool_):
        raise ValueError(
            f"counts must be an integer or bool array, got dtype {c.dtype}; "
            "use counts.astype(np.int32)"
        )
    c = c.astype(np.int64)
    if c.size and c.min() < 0:
        raise ValueError(f"counts must be >= 0, got a minimum of {c.min()}")
    idx = np.minimum(c, len(_COUNT_COLOURS) - 1)
    return _COUNT_COLOURS[idx].astype(np.float32)


# --------------------------------------------------------------------------------------------
# text labels and layout


@functools.lru_cache(maxsize=16)
def _font(size: int) -> ImageFont.FreeTypeFont | ImageFont.ImageFont:
    """DejaVu Sans (shipped with matplotlib) at ``size`` pixels, drawn by Pillow."""
    try:
        from matplotlib import font_manager  # imported when first used

        path = font_manager.findfont("DejaVu Sans", fallback_to_default=True)
        return ImageFont.truetype(path, size)
    except OSError:  # pragma: no cover - a matplotlib without its fonts
        return ImageFont.load_default(size=size)


def _text_size(text: str, font_size: int) -> tuple[int, int, int]:
    """(width, height, line height) of the text block, margins included."""
    font = _font(font_size)
    if hasattr(font, "getmetrics"):
        ascent, descent = font.getmetrics()
        line_h = ascent + descent
    else:  # pragma: no cover - bitmap fallback font
        line_h = font.getbbox("Ag")[3] + 1
    lines = text.split("\n")
    width = max(int(math.ceil(font.getlength(line))) for line in lines)
    margin = max(2, font_size // 4)
    return width + 2 * margin, len(lines) * line_h + 2 * margin, line_h


def _text_strip(text: str, width: int, font_size: int) -> np.ndarray:
    """White text on black, float32 (h, width) in [0, 1]; text past ``width`` is cut off."""
    _, height, line_h = _text_size(text, font_size)
    margin = max(2, font_size // 4)
    canvas = Image.new("L", (width, height), 0)
    draw = ImageDraw.Draw(canvas)
    for k, line in enumerate(text.split("\n")):
        draw.text((margin, margin + k * line_h), line, fill=255, font=_font(font_size))
    return np.asarray(canvas, dtype=np.float32) / 255.0


def label(
    image: ArrayLike, text: str, *, position: str = "above", font_size: int = 12
) -> np.ndarray:
    """A copy of ``image`` with ``text`` in white on a black bar; float32 ``(H', W', 3)``.

    Parameters
    ----------
    image : array_like
        (H, W) or (H, W, 3), float in [0, 1], uint8, uint16 or bool.
    text : str
        The label; ``"\\n"`` separates lines.
    position : {"above", "on"}
        ``"above"`` adds the bar above the image and widens the result to the text's width
        if the image is narrower (the image centred on black), so the text is never cut;
        ``"on"`` draws the bar over the top rows, keeping the shape (long text is cut at
        the right edge).
    font_size : int
        Text height in pixels, >= 6 (DejaVu Sans).

    Returns
    -------
    numpy.ndarray
        float32 ``(H', W', 3)`` display values.

    Examples
    --------
    >>> import numpy as np
    >>> out = label(np.zeros((10, 200)), "a caption")
    >>> out.shape[1], out.shape[0] > 10
    (200, True)
    """
    img = _to_rgb_float(image, "image")
    if not isinstance(text, str):
        raise ValueError(f"text must be a str, got {type(text).__name__}")
    if position not in ("above", "on"):
        raise ValueError(f"position must be 'above' or 'on', got {position!r}")
    validation.integer(font_size, "font_size", 6)
    h, w = img.shape[:2]
    if position == "on":
        out = img.copy()
        strip = _text_strip(text, w, font_size)[:h]
        out[: strip.shape[0]] = strip[..., None]
        return out
    text_w, _, _ = _text_size(text, font_size)
    width = max(w, text_w)
    strip = _text_strip(text, width, font_size)
    out = np.zeros((strip.shape[0] + h, width, 3), dtype=np.float32)
    out[: strip.shape[0]] = strip[..., None]
    x0 = (width - w) // 2
    out[strip.shape[0] :, x0 : x0 + w] = img
    return out


def contact_sheet(
    images: Sequence[ArrayLike],
    labels: Sequence[str] | None = None,
    columns: int | None = None,
    pad: int = 4,
    background: ArrayLike = (0.25, 0.25, 0.25),
    *,
    font_size: int = 12,
) -> np.ndarray:
    """Tile images on a grid with a caption above each; float32 ``(H, W, 3)`` in [0, 1].

    Every cell is as large as the largest image (and as wide as the widest caption), each
    image centred in its cell, so give images of similar sizes (scale them first) to avoid
    gaps; ``softrice.views.contact_sheet`` does that for a frame's buffers.

    Parameters
    ----------
    images : sequence of array_like
        (H, W) grey and (H, W, 3) RGB images (float in [0, 1], uint8, uint16 or bool).
    labels : sequence of str or None
        One caption per image, drawn as white text on a black bar at the top of its cell;
        None for no captions.
    columns : int or None
        Cells per row (filled row by row); default ``ceil(sqrt(len(images)))``.
    pad : int
        Pixels of ``background`` between the cells and around the sheet.
    background : RGB
        The colour of the padding, default dark grey.
    font_size : int
        Caption text height in pixels, >= 6.

    Returns
    -------
    numpy.ndarray
        float32 ``(H, W, 3)`` sheet.

    Examples
    --------
    >>> import numpy as np
    >>> contact_sheet([np.zeros((8, 8)), np.ones((8, 8))], None, columns=2, pad=2).shape
    (12, 22, 3)
    """
    if isinstance(images, np.ndarray) or not isinstance(images, Sequence) or not images:
        raise ValueError("images must be a non-empty list of arrays")
    tiles = [_to_rgb_float(im, f"images[{k}]") for k, im in enumerate(images)]
    n = len(tiles)
    if labels is not None:
        if isinstance(labels, str) or len(labels) != n:
            raise ValueError(f"labels must be a list of {n} strings (one per image) or None")
        if not all(isinstance(t, str) for t in labels):
            raise ValueError("labels must all be str")
    if columns is None:
        columns = math.ceil(math.sqrt(n))
    columns = validation.integer(columns, "columns", 1)
    pad = validation.integer(pad, "pad", 0)
    validation.integer(font_size, "font_size", 6)
    bg = _as_colour(background, "background").astype(np.float32)

    columns = min(columns, n)
    rows = math.ceil(n / columns)
    cell_w = max(t.shape[1] for t in tiles)
    cell_h = max(t.shape[0] for t in tiles)
    label_h = 0
    if labels is not None:
        sizes = [_text_size(t, font_size) for t in labels]
        cell_w = max(cell_w, *(s[0] for s in sizes))
        label_h = max(s[1] for s in sizes)

    sheet_h = rows * (label_h + cell_h) + (rows + 1) * pad
    sheet_w = columns * cell_w + (columns + 1) * pad
    sheet = np.empty((sheet_h, sheet_w, 3), dtype=np.float32)
    sheet[:] = bg
    for k, tile in enumerate(tiles):
        r, c = divmod(k, columns)
        y = pad + r * (label_h + cell_h + pad)
        x = pad + c * (cell_w + pad)
        if labels is not None:
            strip = _text_strip(labels[k], cell_w, font_size)
            sheet[y : y + strip.shape[0], x : x + cell_w] = strip[..., None]
            sheet[y + strip.shape[0] : y + label_h, x : x + cell_w] = 0.0
        h, w = tile.shape[:2]
        ty = y + label_h + (cell_h - h) // 2
        tx = x + (cell_w - w) // 2
        sheet[ty : ty + h, tx : tx + w] = tile
    return sheet


def key_font_size(width: int) -> int:
    """The font size (pixels) of a key strip ``width`` pixels wide: width / 42, 11 to 18.

    Parameters
    ----------
    width : int
        Width of the strip in pixels.

    Returns
    -------
    int
        ``round(width / 42)`` clamped to [11, 18]: readable at 1:1 on a 320-pixel tile and
        not shouting on a 1920-pixel image.

    Examples
    --------
    >>> key_font_size(320), key_font_size(640), key_font_size(1920)
    (11, 15, 18)
    """
    return int(min(18, max(11, round(width / 42))))


def _line_height(font_size: int) -> int:
    font = _font(font_size)
    if hasattr(font, "getmetrics"):
        ascent, descent = font.getmetrics()
        return ascent + descent
    return font.getbbox("Ag")[3] + 1  # pragma: no cover - bitmap fallback font


def _wrap(text: str, width: int, font_size: int) -> list[str]:
    """Greedy word wrap of ``text`` (lines split at "\\n" first) to ``width`` pixels."""
    font = _font(font_size)
    lines: list[str] = []
    for paragraph in text.split("\n"):
        line = ""
        for word in paragraph.split(" "):
            candidate = f"{line} {word}" if line else word
            if line and font.getlength(candidate) > width:
                lines.append(line)
                line = word
            else:
                line = candidate
        lines.append(line)
    return lines


def _place_ticks(ticks, x0: int, bar_w: int, width: int, margin: int, font) -> list:
    """(x of the tick, x of its label, label) for the ticks whose labels do not overlap.

    The first and last tick are placed first, then the inner ones where they fit."""
    order = [0, len(ticks) - 1, *range(1, len(ticks) - 1)][: len(ticks)]
    placed: list[tuple[int, int, int, str]] = []
    for k in dict.fromkeys(order):
        t, text = ticks[k]
        x = x0 + int(round(min(max(float(t), 0.0), 1.0) * (bar_w - 1)))
        w = int(math.ceil(font.getlength(text)))
        left = min(max(x - w // 2, margin), max(margin, width - margin - w))
        gap = margin
        if all(left + w + gap <= a or left >= b + gap for _, a, b, _ in placed):
            placed.append((x, left, left + w, text))
    return [(x, left, text) for x, left, _, text in sorted(placed)]


def legend(
    width: int,
    caption: str,
    *,
    ramp: ArrayLike | None = None,
    ticks: Sequence[tuple[float, str]] = (),
    swatches: Sequence[tuple[ArrayLike, str]] = (),
    font_size: int | None = None,
) -> np.ndarray:
    """A key strip that says what a view's colours mean; float32 ``(h, width, 3)``.

    White text on black: the ``caption`` (word-wrapped to the width), then, if given, a
    colour ramp across the strip with ``ticks`` labelled under it, then the ``swatches``
    (a small square of each colour and its name, flowing into as many lines as needed).
    Ramp and swatch colours are encoded to 8 bit the way :func:`write_png` encodes a view, so
    a PNG of the view and its key holds the very same colour codes in both.

    Parameters
    ----------
    width : int
        Width of the strip in pixels, >= 32.
    caption : str
        What the view shows, e.g. ``"visibility: 0 shadowed .. 1 lit"``; ``"\\n"`` breaks
        lines.
    ramp : array_like or None
        ``(n, 3)`` display colours from the left end (the lowest value) to the right end,
        typically the view's own colouring of ``n`` evenly spaced values.
    ticks : sequence of (float, str)
        Labels under the ramp: the position along it in [0, 1] and the text. The first and
        last are always shown, an inner one only where it does not overlap the others.
    swatches : sequence of (RGB, str)
        Colours (3 numbers in [0, 1]) with their names, e.g. one per cascade.
    font_size : int or None
        Text height in pixels (>= 6); default :func:`key_font_size` of ``width``.

    Returns
    -------
    numpy.ndarray
        float32 ``(h, width, 3)`` in [0, 1]; ``h`` grows with the number of lines.

    Examples
    --------
    >>> import numpy as np
    >>> ramp = colormap(np.linspace(0, 1, 64), "inferno", 0, 1)
    >>> key = legend(320, "visibility", ramp=ramp, ticks=[(0, "0 shadowed"), (1, "1 lit")])
    >>> key.shape[1], key.dtype.name
    (320, 'float32')
    """
    width = validation.integer(width, "width", 32)
    if not isinstance(caption, str):
        raise ValueError(f"caption must be a str, got {type(caption).__name__}")
    size = key_font_size(width) if font_size is None else font_size
    validation.integer(size, "font_size", 6)
    colours = None
    if ramp is not None:
        colours = _as_float(ramp, "ramp")
        if colours.ndim != 2 or colours.shape[1] != 3 or len(colours) < 2:
            raise ValueError(f"ramp must have shape (n, 3) with n >= 2, got {colours.shape}")
    font, line_h, margin = _font(size), _line_height(size), max(3, size // 2)
    lines = _wrap(caption, width - 2 * margin, size)
    items = [(_encode_float(_as_colour(c, f"swatches[{k}]")), str(name))
             for k, (c, name) in enumerate(swatches)]  # fmt: skip
    rows, x = [[]], margin
    for code, name in items:
        w = size + size // 3 + int(math.ceil(font.getlength(name)))
        if rows[-1] and x + w > width - margin:
            rows.append([])
            x = margin
        rows[-1].append((x, code, name))
        x += w + size
    bar_h, tick_h = size, max(2, size // 4)
    height = margin + len(lines) * line_h
    if colours is not None:
        height += margin // 2 + bar_h + tick_h + line_h
    if items:
        height += margin // 2 + len(rows) * line_h
    canvas = Image.new("RGB", (width, height + margin), (0, 0, 0))
    draw = ImageDraw.Draw(canvas)
    y = margin
    for line in lines:
        draw.text((margin, y), line, fill=(255, 255, 255), font=font)
        y += line_h
    if colours is not None:
        y += margin // 2
        bar_w = width - 2 * margin
        pick = np.rint(np.linspace(0, len(colours) - 1, bar_w)).astype(np.intp)
        bar = np.repeat(_encode_float(colours[pick])[None], bar_h, axis=0)
        canvas.paste(Image.fromarray(bar, "RGB"), (margin, y))
        y += bar_h
        for tx, left, text in _place_ticks(list(ticks), margin, bar_w, width, margin, font):
            draw.line([(tx, y), (tx, y + tick_h - 1)], fill=(255, 255, 255))
            draw.text((left, y + tick_h), text, fill=(255, 255, 255), font=font)
        y += tick_h + line_h
    if items:
        y += margin // 2
        box = max(4, size - 2)
        for row in rows:
            top = y + (line_h - box) // 2
            for x, code, name in row:
                fill = tuple(int(v) for v in code)
                draw.rectangle([x, top, x + box - 1, top + box - 1], fill=fill, outline=(128,) * 3)
                draw.text((x + size + size // 3, y), name, fill=(255, 255, 255), font=font)
            y += line_h
    return np.asarray(canvas, dtype=np.float32) / 255.0


def upscale(
    image: ArrayLike,
    factor: int,
    *,
    grid: bool = False,
    grid_colour: ArrayLike = (0.35, 0.35, 0.35),
) -> np.ndarray:
    """Nearest-neighbour enlargement: each pixel becomes a ``factor`` x ``factor`` block.

    For showing tiny rasterizer tests (16 x 16 pixels) in lessons.

    Parameters
    ----------
    image : array_like
        (H, W) or (H, W, C) array of any dtype.
    factor : int
        Block size, >= 1.
    grid : bool
        Draw 1-pixel lines of ``grid_colour`` on the first row and column of every block and
        on the last row and column, so pixel ``(i, j)`` is the cell whose top-left grid corner
        is at ``(i*factor, j*factor)``; needs ``factor >= 3`` and a float, uint8 or uint16
        image.
    grid_colour : RGB
        In [0, 1]; its mean for grey images, alpha 1 for RGBA.

    Returns
    -------
    numpy.ndarray
        The dtype of ``image``, shape ``(H*factor, W*factor[, C])``.

    Examples
    --------
    >>> import numpy as np
    >>> upscale(np.array([[1, 2]], np.uint8), 2).tolist()
    [[1, 1, 2, 2], [1, 1, 2, 2]]
    """
    a = validation.as_array(image, "image")
    if a.ndim not in (2, 3) or 0 in a.shape:
        raise ValueError(f"image must have shape (H, W) or (H, W, C) with H, W >= 1, got {a.shape}")
    factor = validation.integer(factor, "factor", 1)
    out = np.repeat(np.repeat(a, factor, axis=0), factor, axis=1)
    if not grid:
        return out
    if factor < 3:
        raise ValueError(f"grid=True needs factor >= 3 to leave room in the cells, got {factor}")
    colour = _as_colour(grid_colour, "grid_colour")
    if np.issubdtype(a.dtype, np.floating):
        scale = 1.0
    elif a.dtype in (np.uint8, np.uint16):
        scale = float(np.iinfo(a.dtype).max)
    else:
        raise ValueError(
            f"grid=True needs a float, uint8 or uint16 image, got dtype {a.dtype}; "
            "colour it first (e.g. ids_to_rgb) or pass grid=False"
        )
    if a.ndim == 2:
        value: np.ndarray = np.asarray(colour.mean())
    elif a.shape[2] == 3:
        value = colour
    elif a.shape[2] == 4:
        value = np.append(colour, 1.0)
    else:
        value = np.full(a.shape[2], colour.mean())
    value = value * scale
    if scale != 1.0:
        value = np.round(value)
    value = value.astype(a.dtype)
    out[::factor] = value
    out[:, ::factor] = value
    out[-1] = value
    out[:, -1] = value
    return out
