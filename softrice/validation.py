"""Checks of values at the public boundary: one-line ``ValueError`` messages.

Every public function of softrice checks what it is given before it works, so a mistake
shows up where it was made and not as a NaN three stages later. The checks are few and
small, and all say the same thing the same way::

    <name> must be <what would be valid>, got <what was given>

(``cascades must be a whole number from 1 to 8, got 9``). Each returns the value in its
canonical type (``int``, ``float``, ``bool``, an ``ndarray``), so a caller can write
``n = validation.integer(n, "taps", 1, 256)`` and go on.

The table of ``render``'s options (``softrice.settings``) is built on these checks; so are
the scene's (``softrice.scene``) and obscurance's (``softrice.obscurance._common``) inputs.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Iterable
from typing import Any

import numpy as np
from numpy.typing import ArrayLike


def _got(value: Any) -> str:
    return f"got {value!r}"


def suggestion(value: Any, valid: Iterable[Any]) -> str:
    """``" (did you mean 'pcf'?)"`` when a word is a near miss of one valid word (another
    case, a typo: ``difflib``'s closest match), else ``""``.

    Examples
    --------
    >>> suggestion("PCF", ("hard", "pcf")), suggestion("ssao", ("ls", "mbvo"))
    (" (did you mean 'pcf'?)", '')
    """
    if not isinstance(value, str):
        return ""
    words = {str(v): v for v in valid if v is not None}
    folded = {w.lower(): w for w in words}
    if value.lower() in folded:
        return f" (did you mean {folded[value.lower()]!r}?)"
    close = difflib.get_close_matches(value, words, n=1, cutoff=0.75)
    return f" (did you mean {close[0]!r}?)" if close else ""


def _fail(name: str, what: str, value: Any) -> ValueError:
    return ValueError(f"{name} must be {what}, {_got(value)}")


def _range_text(lo: float | None, hi: float | None, lo_open: bool, hi_open: bool) -> str:
    """`` from 1 to 8``, `` >= 0``, `` > 0``, `` in (0, 180)`` or ``""``."""
    if lo is None and hi is None:
        return ""
    if hi is None:
        return f" {'>' if lo_open else '>='} {lo:g}"
    if lo is None:
        return f" {'<' if hi_open else '<='} {hi:g}"
    if not (lo_open or hi_open):
        return f" from {lo:g} to {hi:g}"
    return f" in {'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"


def _in_range(x: float, lo: float | None, hi: float | None, lo_open: bool, hi_open: bool) -> bool:
    above = lo is None or (x > lo if lo_open else x >= lo)
    below = hi is None or (x < hi if hi_open else x <= hi)
    return above and below


def number(
    value: Any,
    name: str,
    lo: float | None = None,
    hi: float | None = None,
    *,
    lo_open: bool = False,
    hi_open: bool = False,
    unit: str = "",
    what: str = "",
) -> float:
    """A finite real number in ``[lo, hi]`` (an end is open if ``lo_open`` / ``hi_open``).

    Parameters
    ----------
    value
        What was given: an int, float or NumPy scalar (not a bool, not a string).
    name
        The argument's name, for the message.
    lo, hi
        The bounds (None: unbounded on that side).
    lo_open, hi_open
        Whether the bound itself is excluded.
    unit
        Appended to the description, e.g. ``"metres"``.
    what
        The whole description instead (e.g. ``"degrees in (0, 180)"``); the bounds are
        still checked.

    Returns
    -------
    float
        ``value`` as a Python float.

    Examples
    --------
    >>> number(0.5, "blend", 0, 0.5)
    0.5
    >>> number(0, "radius", 0, lo_open=True)
    Traceback (most recent call last):
    ValueError: radius must be a number > 0, got 0
    """
    if not what:
        what = f"a number{_range_text(lo, hi, lo_open, hi_open)}" + (f" ({unit})" if unit else "")
    if isinstance(value, bool | str | bytes):
        raise _fail(name, what, value)
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise _fail(name, what, value) from None
    if not (math.isfinite(x) and _in_range(x, lo, hi, lo_open, hi_open)):
        raise _fail(name, what, value)
    return x


def integer(value: Any, name: str, lo: int | None = None, hi: int | None = None) -> int:
    """A whole number (``int`` or NumPy integer, not a bool or float) in ``[lo, hi]``.

    Parameters
    ----------
    value, name
        As in :func:`number`.
    lo, hi
        Inclusive bounds (None: unbounded on that side).

    Returns
    -------
    int
        ``value`` as a Python int.

    Examples
    --------
    >>> integer(4, "cascades", 1, 8)
    4
    >>> integer(2.0, "cascades", 1, 8)
    Traceback (most recent call last):
    ValueError: cascades must be a whole number from 1 to 8, got 2.0
    """
    what = f"a whole number{_range_text(lo, hi, False, False)}"
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise _fail(name, what, value)
    if not _in_range(int(value), lo, hi, False, False):
        raise _fail(name, what, value)
    return int(value)


def _same(a: Any, b: Any) -> bool:
    """``a == b`` for plain values; never True for a bool against a number, never raising."""
    if isinstance(a, bool | np.bool_) != isinstance(b, bool | np.bool_):
        return False
    equal = a == b  # an array gives an array: not a match
    return equal is True or equal is np.True_


def choice(value: Any, name: str, valid: Iterable[Any]) -> Any:
    """One of ``valid`` (compared with ``==``; None may be one of them).

    Parameters
    ----------
    value, name
        As in :func:`number`.
    valid
        The allowed values, listed in the message in this order.

    Returns
    -------
    object
        ``value`` itself.

    Examples
    --------
    >>> choice("log", "splits", ("log", "adaptive"))
    'log'
    >>> choice("psm", "partition", ("pssm", "sdsm"))
    Traceback (most recent call last):
    ValueError: partition must be one of 'pssm', 'sdsm', got 'psm' (did you mean 'pssm'?)
    """
    valid = tuple(valid)
    if not any(_same(value, v) for v in valid):
        raise ValueError(f"{name} must be one of {', '.join(repr(v) for v in valid)}, "
                         f"{_got(value)}{suggestion(value, valid)}")  # fmt: skip
    return value


def boolean(value: Any, name: str) -> bool:
    """True or False (also NumPy's bool; not 0 and 1, which are more often a slip).

    Examples
    --------
    >>> boolean(np.True_, "stabilize")
    True
    >>> boolean("yes", "stabilize")
    Traceback (most recent call last):
    ValueError: stabilize must be True or False, got 'yes'
    """
    if not isinstance(value, bool | np.bool_):
        raise _fail(name, "True or False", value)
    return bool(value)


def known_keys(
    keys: Iterable[str], valid: Iterable[str], what: str = "key", where: str = ""
) -> None:
    """Raise ValueError for the first of ``keys`` that is not in ``valid``, listing those.

    Examples
    --------
    >>> known_keys({"zoom": 2}, ("eye", "target"), where=" in [camera]")
    Traceback (most recent call last):
    ValueError: unknown key 'zoom' in [camera]; valid keys: eye, target
    """
    valid = tuple(valid)
    for key in keys:
        if key not in valid:
            raise ValueError(f"unknown {what} {key!r}{where}; valid {what}s: {', '.join(valid)}")


def array(value: ArrayLike, name: str, dtype: type, shape_text: str) -> np.ndarray:
    """``value`` as a new array of ``dtype``; ValueError naming the expected shape.

    Parameters
    ----------
    value
        Anything ``np.array`` accepts.
    name
        The argument's name, for the message.
    dtype
        The dtype to convert to (e.g. ``np.float64``).
    shape_text
        The expected shape in words for the message, e.g. ``"(N, 3)"``; the shape itself
        is checked by the caller.

    Returns
    -------
    ndarray
        A copy of ``value`` with ``dtype``.

    Examples
    --------
    >>> array([1, 2, 3], "translate", np.float64, "(3,)")
    array([1., 2., 3.])
    """
    try:
        return np.array(value, dtype=dtype)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{name} must be an array of shape {shape_text}, {_got(value)}") from e


def vector3(value: ArrayLike, name: str) -> np.ndarray:
    """Three finite numbers as a float64 array of shape (3,).

    Examples
    --------
    >>> vector3((0, 1, 5), "eye")
    array([0., 1., 5.])
    >>> vector3((0, 1), "eye")
    Traceback (most recent call last):
    ValueError: eye must be 3 finite numbers, got (0, 1)
    """
    a = array(value, name, np.float64, "(3,)")
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise _fail(name, "3 finite numbers", value)
    return a


def float_dtype(value: ArrayLike, name: str, what: str = "") -> np.ndarray:
    """``value`` as an array whose dtype is float32 or float64 (it is not converted).

    Parameters
    ----------
    value
        An array of floats.
    name
        The argument's name, for the message.
    what
        Appended to the description, e.g. ``"NaN where empty"``.

    Returns
    -------
    ndarray
        ``np.asarray(value)``.

    Examples
    --------
    >>> float_dtype(np.zeros(2, np.float32), "depth").dtype
    dtype('float32')
    >>> float_dtype(np.zeros(2, np.int32), "depth")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ValueError: depth must be float32 or float64, got dtype int32; convert with ...
    """
    a = np.asarray(value)
    if a.dtype not in (np.float32, np.float64):
        extra = f" ({what})" if what else ""
        raise ValueError(
            f"{name} must be float32 or float64{extra}, got dtype {a.dtype}; convert with "
            f"{name}.astype(np.float32)"
        )
    return a


def float_type(dtype: Any, name: str = "dtype") -> np.dtype:
    """A dtype argument that names float32 or float64, as an ``np.dtype``.

    Parameters
    ----------
    dtype
        Anything ``np.dtype`` accepts (``np.float32``, ``"float64"``, ...).
    name
        The argument's name, for the message.

    Returns
    -------
    numpy.dtype
        ``np.dtype(dtype)``.

    Examples
    --------
    >>> float_type(np.float32)
    dtype('float32')
    >>> float_type(np.int16)
    Traceback (most recent call last):
    ValueError: dtype must be float32 or float64, got int16
    """
    try:
        dt = np.dtype(dtype)
    except TypeError:
        raise _fail(name, "float32 or float64", dtype) from None
    if dt not in (np.float32, np.float64):
        raise ValueError(f"{name} must be float32 or float64, got {dt}")
    return dt


def as_array(value: ArrayLike, name: str) -> np.ndarray:
    """``np.asarray(value)``; a ragged list or the like raises ValueError naming ``name``.

    Examples
    --------
    >>> as_array([[1, 2], [3]], "ids")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ValueError: ids must be an array, got list: ...
    """
    try:
        return np.asarray(value)
    except (TypeError, ValueError) as e:  # ragged lists and the like
        raise ValueError(f"{name} must be an array, got {type(value).__name__}: {e}") from None


def real_array(value: ArrayLike, name: str) -> np.ndarray:
    """``np.asarray(value)`` if it holds real numbers (float or int, not bool), else ValueError.

    Parameters
    ----------
    value
        Anything ``np.asarray`` accepts (a ragged list is refused).
    name
        The argument's name, for the message.

    Returns
    -------
    ndarray
        ``np.asarray(value)``, not converted.

    Examples
    --------
    >>> real_array([1, 2], "x").dtype.kind
    'i'
    >>> real_array([True], "x")
    Traceback (most recent call last):
    ValueError: x must be a real-valued (float or int) array, got dtype bool
    """
    a = as_array(value, name)
    if a.dtype.kind not in "fiu":
        raise ValueError(f"{name} must be a real-valued (float or int) array, got dtype {a.dtype}")
    return a


def shaped(a: np.ndarray, name: str, shape_text: str) -> np.ndarray:
    """``a`` if its shape matches ``shape_text``, e.g. ``"(H, W, 3)"``, else ValueError.

    A letter stands for any size, a number for that size, and a leading ``...`` for any
    number of leading axes.

    Examples
    --------
    >>> shaped(np.zeros((2, 5, 3)), "image", "(H, W, 3)").shape
    (2, 5, 3)
    >>> shaped(np.zeros((2, 5)), "image", "(H, W, 3)")
    Traceback (most recent call last):
    ValueError: image must have shape (H, W, 3), got (2, 5)
    """
    dims = [d.strip() for d in shape_text.strip("()").split(",") if d.strip()]
    shape = a.shape
    if dims and dims[0] == "...":
        dims, shape = dims[1:], shape[max(0, a.ndim - len(dims) + 1) :]
        fits = a.ndim >= len(dims)
    else:
        fits = a.ndim == len(dims)
    if not (fits and all(d.isalpha() or int(d) == n for d, n in zip(dims, shape, strict=True))):
        raise ValueError(f"{name} must have shape {shape_text}, got {a.shape}")
    return a


def positive(value: Any, name: str, unit: str = "") -> float:
    """A finite number > 0 ("<name> must be a positive number[ (unit)], got ...").

    Examples
    --------
    >>> positive(2, "radius")
    2.0
    >>> positive(-1, "radius", "metres")
    Traceback (most recent call last):
    ValueError: radius must be a positive number (metres), got -1
    """
    what = "a positive number" + (f" ({unit})" if unit else "")
    return number(value, name, 0.0, lo_open=True, what=what)
