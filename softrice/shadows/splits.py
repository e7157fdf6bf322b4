"""Split distances: how to cut the camera's depth range into shadow cascades.

A cascaded shadow map gives each of ``m`` depth intervals ``[C_i, C_{i+1}]`` of the camera
frustum its own shadow map (docs/techniques.md). Every function here returns the ``m + 1`` view
depths ``C_0 < C_1 < ... < C_m`` (positive distances along the camera's forward axis, float64).

PSSM (Zhang, Sun, Xu and Lun, "Parallel-split shadow maps for large-scale virtual
environments", VRCIA 2006, doi 10.1145/1128923.1128975), over the camera's ``[n, f]``:

- uniform:   ``C_i = n + (f - n) i / m``   (too coarse near the eye)
- log:       ``C_i = n (f / n)^(i / m)``   (equal perspective aliasing per cascade; too fine near)
- practical: ``C_i = lam * log_i + (1 - lam) * uniform_i``, ``lam`` in [0, 1]

SDSM (Lauritzen, Salvi and Lefohn, "Sample distribution shadow maps", I3D 2011)
first reduces the depth buffer to the range the visible samples really occupy,
``[z_min, z_max]``, then partitions that:

- :func:`sdsm_log_splits`: ``C_i = z_min (z_max / z_min)^(i / m)``
- :func:`sdsm_adaptive_splits`: from a histogram of the sample depths, in log depth, so that
  empty depth ranges get no cascade (the paper's and Intel's "adaptive" schemes; softrice's
  reading is documented on the function).
- :func:`sdsm_kmeans_splits`: k-means clustering of the samples' log depths (the paper's
  third scheme): a few Lloyd iterations from the log splits' clusters, each cascade one
  cluster.

:func:`partition_index` assigns every pixel its cascade. Lesson 05 (``lessons/05_pssm.py``)
plots the PSSM schemes side by side; lesson 06 (``lessons/06_sdsm_reduction.py``) the SDSM ones.

Numerics: the log terms are computed as ``exp(log n + (log f - log n) i / m)``, so
``f / n`` never overflows and ``near = 1e-4, far = 1e7`` stays finite. The endpoints are set
exactly (``C_0 == near``, ``C_m == far``) and a final pass nudges any interior value that
rounding left equal to its neighbour by one float (``numpy.nextafter``), so the result is
strictly increasing whenever ``(near, far)`` holds enough floats; otherwise ``ValueError``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from softrice import validation

MAX_CASCADES = 16
MAX_BINS = 1 << 20
BALANCES = ("depth", "samples")
#: Lloyd iterations of :func:`sdsm_kmeans_splits` unless told otherwise.
KMEANS_ITERATIONS = 8
MAX_ITERATIONS = 1000
MAX_KMEANS_BINS = 1024  # the start's dynamic programme holds (bins + 1)^2 run costs


# ---------------------------------------------------------------------------------------------
# validation


def _depth_range(lo: object, hi: object, lo_name: str, hi_name: str) -> tuple[float, float]:
    a = validation.number(lo, lo_name, 0.0, lo_open=True, what="a finite distance > 0")
    b = validation.number(hi, hi_name, what=f"finite and > {lo_name}")
    if not b > a:
        raise ValueError(
            f"{hi_name} must be finite and > {lo_name}, got {hi_name}={hi!r}, {lo_name}={lo!r}"
        )
    return a, b


def _cascade_count(m: object) -> int:
    return validation.integer(m, "m (the number of cascades)", 1, MAX_CASCADES)


def _blend(lam: object) -> float:
    return validation.number(lam, "lam (the PSSM log/uniform blend)", 0.0, 1.0)


def _strictly_increasing(c: np.ndarray, lo_name: str, hi_name: str) -> np.ndarray:
    """``c`` with exact endpoints and interior values nudged apart by single floats."""
    c = c.copy()
    for i in range(1, len(c) - 1):
        c[i] = max(c[i], np.nextafter(c[i - 1], np.inf))
    for i in range(len(c) - 2, 0, -1):
        c[i] = min(c[i], np.nextafter(c[i + 1], -np.inf))
    if not np.all(np.diff(c) > 0.0):
        raise ValueError(
            f"{hi_name} - {lo_name} is too small to hold {len(c) - 1} cascades as distinct "
            f"float64 values ({lo_name}={float(c[0])!r}, {hi_name}={float(c[-1])!r}); "
            "widen the range"
        )
    return c


# ---------------------------------------------------------------------------------------------
# PSSM


def _fractions(m: int) -> np.ndarray:
    return np.arange(m + 1, dtype=np.float64) / m


def _uniform(n: float, f: float, m: int) -> np.ndarray:
    c = n + (f - n) * _fractions(m)
    c[0], c[-1] = n, f
    return c


def _log(n: float, f: float, m: int) -> np.ndarray:
    log_n = math.log(n)
    c = np.exp(log_n + (math.log(f) - log_n) * _fractions(m))
    c[0], c[-1] = n, f
    return c


def uniform_splits(near: float, far: float, m: int) -> np.ndarray:
    """Uniform splits ``C_i = n + (f - n) i / m`` of the camera's depth range.

    Parameters
    ----------
    near, far : float
        The camera's near and far planes, view depths in metres, ``0 < near < far``.
    m : int
        Number of cascades, 1 to ``MAX_CASCADES``.

    Returns
    -------
    numpy.ndarray
        (m + 1,) float64 strictly increasing split depths, ``C_0 == near``, ``C_m == far``.

    References
    ----------
    .. [1] F. Zhang, H. Sun, L. Xu and L. K. Lau, "Parallel-split shadow maps for large-scale
       virtual environments", VRCIA 2006 (the split schemes).
       https://doi.org/10.1145/1128923.1128975

    Examples
    --------
    >>> uniform_splits(1.0, 9.0, 4).tolist()
    [1.0, 3.0, 5.0, 7.0, 9.0]
    """
    n, f = _depth_range(near, far, "near", "far")
    return _strictly_increasing(_uniform(n, f, _cascade_count(m)), "near", "far")


def log_splits(near: float, far: float, m: int) -> np.ndarray:
    """Logarithmic splits ``C_i = n (f / n)^(i / m)``: every cascade spans the same depth ratio.

    Equal ratios give every cascade the same perspective aliasing, the theoretical optimum,
    but spend most texels just behind a small near plane.

    Parameters
    ----------
    near, far, m
        As in :func:`uniform_splits`.

    Returns
    -------
    numpy.ndarray
        (m + 1,) float64 split depths in geometric progression from near to far.

    References
    ----------
    .. [1] F. Zhang et al., VRCIA 2006: see :func:`uniform_splits`.

    Examples
    --------
    >>> log_splits(1.0, 16.0, 4).round(12).tolist()
    [1.0, 2.0, 4.0, 8.0, 16.0]
    """
    n, f = _depth_range(near, far, "near", "far")
    return _strictly_increasing(_log(n, f, _cascade_count(m)), "near", "far")


def practical_splits(near: float, far: float, m: int, lam: float = 0.5) -> np.ndarray:
    """Zhang et al.'s practical splits ``C_i = lam n (f/n)^(i/m) + (1 - lam)(n + (f - n) i/m)``.

    The blend of the logarithmic scheme (right in theory, too fine near the eye) and the
    uniform one (too coarse near the eye). ``lam = 0`` gives exactly :func:`uniform_splits`,
    ``lam = 1`` exactly :func:`log_splits`. Lesson 05 (``lessons/05_pssm.py``) compares them.

    Parameters
    ----------
    near, far, m
        As in :func:`uniform_splits`.
    lam : float, optional
        The weight of the logarithmic scheme, in [0, 1].

    Returns
    -------
    numpy.ndarray
        (m + 1,) float64 blended split depths, strictly increasing, near to far.

    References
    ----------
    .. [1] F. Zhang et al., VRCIA 2006 (the practical scheme): see :func:`uniform_splits`.

    Examples
    --------
    With ``n = 1, f = 100, m = 2`` the log split is 10 and the uniform one 50.5, so the
    middle split is their mean, 30.25:

    >>> practical_splits(1.0, 100.0, 2, lam=0.5).tolist()
    [1.0, 30.25, 100.0]
    """
    n, f = _depth_range(near, far, "near", "far")
    m, lam = _cascade_count(m), _blend(lam)
    c = lam * _log(n, f, m) + (1.0 - lam) * _uniform(n, f, m)
    c[0], c[-1] = n, f
    return _strictly_increasing(c, "near", "far")


# ---------------------------------------------------------------------------------------------
# SDSM


def sdsm_log_splits(z_min: float, z_max: float, m: int) -> np.ndarray:
    """SDSM log splits over the reduced range: ``C_i = z_min (z_max / z_min)^(i / m)``.

    :func:`log_splits` applied to the depth range the visible samples occupy (found by
    ``reduce.depth_bounds``) instead of the camera's near and far planes.

    Parameters
    ----------
    z_min, z_max : float
        Smallest and largest view depth of the visible samples, metres, ``0 < z_min < z_max``.
    m : int
        Number of cascades, 1 to ``MAX_CASCADES``.

    Returns
    -------
    numpy.ndarray
        (m + 1,) float64 strictly increasing split depths from ``z_min`` to ``z_max``.

    References
    ----------
    .. [1] A. Lauritzen, M. Salvi and A. Lefohn, "Sample distribution shadow maps", I3D 2011
       (partitioning the reduced depth range).
       https://doi.org/10.1145/1944745.1944761

    Examples
    --------
    >>> sdsm_log_splits(0.5, 8.0, 4).round(12).tolist()
    [0.5, 1.0, 2.0, 4.0, 8.0]
    """
    a, b = _depth_range(z_min, z_max, "z_min", "z_max")
    return _strictly_increasing(_log(a, b, _cascade_count(m)), "z_min", "z_max")


@dataclass(frozen=True, eq=False)
class AdaptiveSplits:
    """The result of :func:`sdsm_adaptive_splits`: ``k <= m`` cascades, none of them empty.

    ``splits`` (k + 1,) float64 strictly increasing view depths; ``counts`` (k,) int64, the
    number of samples :func:`partition_index` puts in each cascade (all > 0).

    Attributes
    ----------
    splits : numpy.ndarray
        (k + 1,) float64 read-only split depths in metres.
    counts : numpy.ndarray
        (k,) int64 read-only samples per cascade.

    Examples
    --------
    Two distinct depths and three cascades asked for: only two can hold samples.

    >>> s = sdsm_adaptive_splits([2.0, 2.0, 8.0], 3)
    >>> s.cascades, s.counts.tolist()
    (2, [2, 1])
    """

    splits: np.ndarray
    counts: np.ndarray

    @property
    def cascades(self) -> int:
        """The number of cascades ``k`` (may be fewer than the ``m`` asked for)."""
        return len(self.counts)


def _valid_samples(sample_depths: ArrayLike) -> np.ndarray:
    try:
        z = np.asarray(sample_depths, dtype=np.float64).ravel()
    except (TypeError, ValueError) as e:
        raise ValueError(
            f"sample_depths must be an array of view depths, got {sample_depths!r}"
        ) from e
    z = z[np.isfinite(z) & (z > 0.0)]
    if z.size == 0:
        raise ValueError("sample_depths has no finite, positive depths (is the frame empty?)")
    return z


def _bin_count(bins: object) -> int:
    return validation.integer(bins, "bins", 1, MAX_BINS)


def _log_depth_bins(z: np.ndarray, bins: int) -> np.ndarray:
    """Histogram bin of each sample: ``bins`` equal steps of log depth over [z_min, z_max]."""
    log_z = np.log(z)
    a, b = float(log_z.min()), float(log_z.max())
    if not b > a:  # distinct depths whose logs round together (z ~ 1e300): one bin
        return np.zeros(z.size, dtype=np.int64)
    idx = np.floor((log_z - a) * (bins / (b - a))).astype(np.int64)
    return np.clip(idx, 0, bins - 1)


def _cascade_starts(counts: np.ndarray, m: int, balance: str) -> np.ndarray:
    """First histogram bin of each cascade (sorted, distinct, all populated)."""
    if balance == "depth":
        groups = np.array_split(np.flatnonzero(counts), m)
        return np.array([g[0] for g in groups if g.size], dtype=np.int64)
    cumulative = np.cumsum(counts)
    targets = np.arange(m) * (cumulative[-1] / m)
    return np.unique(np.searchsorted(cumulative, targets, side="right"))


def sdsm_adaptive_splits(
    sample_depths: ArrayLike, m: int, bins: int = 256, *, balance: str = "depth"
) -> AdaptiveSplits:
    """SDSM splits that give no cascade to empty depth ranges, from a log-depth histogram.

    The finite, positive entries of ``sample_depths`` (any shape; NaN marks empty pixels) are
    binned in ``bins`` equal steps of log depth over their own ``[z_min, z_max]``. The
    populated bins are then grouped into consecutive runs, one run per cascade:

    - ``balance="depth"`` (default): equal numbers of populated bins, i.e. each cascade covers
      the same *occupied* log-depth ratio. This is :func:`sdsm_log_splits` with the empty bins
      cut out: on samples that fill the range evenly in log depth it gives the log splits (to
      within one bin), and an empty range of depths costs nothing.
    - ``balance="samples"``: each cascade starts at the bin holding its ``i * N / m``-th sample,
      so cascades hold similar numbers of samples (quantiles in log depth). Beware: a crowded
      depth (a wall filling most of the screen) takes most quantiles, and everything behind
      it then shares one cascade of a large depth ratio.

    Each split ``C_i`` (``i < k``) is the smallest sample depth of its cascade's first bin and
    ``C_k = z_max``; every cascade therefore starts at one of its own samples, and a split never
    lies inside an empty range: an empty range of depths always sits at the *end* of the
    cascade before it (where :func:`partition_index` never sends a pixel). The result has
    ``k <= m`` cascades, all with samples; ``k < m`` exactly when fewer than ``m`` distinct
    first bins exist: with ``"depth"`` when fewer than ``m`` bins are populated (then
    ``k`` = the number of populated bins), with ``"samples"`` when one bin holds more than
    ``N / m`` samples (two quantiles share it). A last cascade whose samples all share one
    depth ``z`` (or a frame with a single depth) ends at ``nextafter(z, inf)``.

    Parameters
    ----------
    sample_depths : array_like
        View depths of the visible samples in metres, any shape; non-finite and non-positive
        entries (empty pixels) are ignored.
    m : int
        Largest number of cascades, 1 to ``MAX_CASCADES``.
    bins : int, optional
        Number of histogram bins in log depth, 1 to ``MAX_BINS``.
    balance : {"depth", "samples"}, optional
        What the cascades share equally (see above).

    Returns
    -------
    AdaptiveSplits
        ``splits`` (k + 1,) and ``counts`` (k,) of the ``k <= m`` non-empty cascades.

    References
    ----------
    .. [1] A. Lauritzen, M. Salvi and A. Lefohn, "Sample distribution shadow maps", I3D 2011
       (adaptive partitioning from a depth histogram).
       https://doi.org/10.1145/1944745.1944761

    Examples
    --------
    Two samples near the eye, two far away and nothing in between: the far cascade starts
    at the first far sample instead of wasting texels on the empty range.

    >>> s = sdsm_adaptive_splits([1.0, 1.1, 100.0, 110.0], 2)
    >>> s.splits.tolist(), s.counts.tolist()
    ([1.0, 100.0, 110.0], [2, 2])
    """
    m, bins = _cascade_count(m), _bin_count(bins)
    validation.choice(balance, "balance", BALANCES)
    z = _valid_samples(sample_depths)
    z_min, z_max = float(z.min()), float(z.max())
    if z_min == z_max:
        return _adaptive([z_min, z_max], [z.size])
    idx = _log_depth_bins(z, bins)
    counts = np.bincount(idx, minlength=bins)
    lowest = np.full(bins, np.inf)
    np.minimum.at(lowest, idx, z)
    starts = _cascade_starts(counts, m, balance)
    return _adaptive(np.append(lowest[starts], z_max), np.add.reduceat(counts, starts))


def _nearest_centre(x: np.ndarray, centres: np.ndarray) -> np.ndarray:
    """Cluster of each value: the nearest of the sorted, distinct ``centres`` (ties go up).

    In one dimension the nearest centre changes at the midpoints between neighbours, so a
    sorted search of the midpoints assigns every value.
    """
    return np.searchsorted(0.5 * (centres[1:] + centres[:-1]), x, side="right")


def _histogram_optimum(z: np.ndarray, x: np.ndarray, m: int, bins: int) -> np.ndarray:
    """Cluster of each sample in the least-squares partition of ``x`` cut at histogram bins.

    The populated log-depth bins are grouped into at most ``m`` runs minimising the summed
    squared deviation of the samples' ``x`` from their run's mean: a dynamic programme over
    the runs' last bins, each run's cost from prefix sums of ``1, x, x^2``.
    """
    idx = _log_depth_bins(z, bins)
    populated, idx = np.unique(idx, return_inverse=True)
    p = populated.size
    xc = x - x.mean()  # centred, so the prefix sums do not cancel
    prefix = [np.concatenate([[0.0], np.cumsum(np.bincount(idx, weights=v, minlength=p))])
              for v in (np.ones_like(xc), xc, xc * xc)]  # fmt: skip
    n, s1, s2 = (q[None, :] - q[:, None] for q in prefix)  # run of bins [a, i): [a, i]
    with np.errstate(invalid="ignore", divide="ignore"):
        cost = np.where(n > 0, s2 - s1 * s1 / n, np.inf)
    best = np.full(p + 1, np.inf)
    best[0] = 0.0
    starts = []
    for _ in range(min(m, p)):
        total = best[:, None] + cost
        starts.append(np.argmin(total, axis=0))
        best = total[starts[-1], np.arange(p + 1)]
    bounds = [p]  # backtrack: p, then the first bin of the last run, ..., 0
    for start in reversed(starts):
        bounds.append(int(start[bounds[-1]]))
    run_starts = np.array(bounds[::-1][1:-1], dtype=np.int64)  # first bins of runs 1..k-1
    return np.searchsorted(run_starts, idx, side="right")


def _lloyd_centres(x: np.ndarray, labels: np.ndarray, m: int) -> np.ndarray:
    """Sorted centres for the next assignment: the mean of every non-empty cluster, plus, while
    fewer than ``m``, new centres at the samples farthest from their own cluster's mean."""
    k = int(labels.max()) + 1
    counts = np.bincount(labels, minlength=k)
    means = np.bincount(labels, weights=x, minlength=k) / np.maximum(counts, 1)
    centres = means[counts > 0]
    if centres.size < m:
        # the farthest samples first; distinct values only, so no centre is repeated
        farthest = x[np.argsort(-np.abs(x - means[labels]), kind="stable")]
        _, first = np.unique(farthest, return_index=True)
        extra = farthest[np.sort(first)]
        extra = extra[~np.isin(extra, centres)]
        centres = np.concatenate([centres, extra[: m - centres.size]])
    return np.sort(centres)


def kmeans_cost(log_depths: ArrayLike, labels: ArrayLike) -> float:
    """The k-means objective: squared distance of every value to its cluster's mean, summed.

    Parameters
    ----------
    log_depths : array_like
        (N,) values (log view depths for :func:`sdsm_kmeans_splits`).
    labels : array_like
        (N,) int cluster of every value, 0 to k - 1.

    Returns
    -------
    float
        ``sum_i (x_i - mean of x over i's cluster)^2``.

    Examples
    --------
    >>> kmeans_cost([0.0, 2.0, 10.0], [0, 0, 1])
    2.0
    """
    x = np.asarray(log_depths, dtype=np.float64).ravel()
    c = np.asarray(labels, dtype=np.int64).ravel()
    k = int(c.max()) + 1 if c.size else 0
    counts = np.bincount(c, minlength=k)
    means = np.bincount(c, weights=x, minlength=k) / np.maximum(counts, 1)
    return float(np.sum((x - means[c]) ** 2))


def sdsm_kmeans_splits(
    sample_depths: ArrayLike, m: int, iterations: int = KMEANS_ITERATIONS, bins: int = 256
) -> AdaptiveSplits:
    """SDSM splits from k-means clustering of the samples' log depths, one cascade a cluster.

    The finite, positive entries of ``sample_depths`` are clustered in ``x = log z``, where
    equal steps are equal depth ratios (equal perspective aliasing, as in
    :func:`sdsm_log_splits`), minimising the k-means objective ``sum (x - mu_c(x))^2``
    (:func:`kmeans_cost`; ``mu_c`` the mean of ``x`` over the sample's cluster). The start
    is that objective's exact minimum over partitions cut at the edges of a ``bins``-bin
    log-depth histogram (a dynamic programme over the populated bins, ``O(m bins^2)``).
    Lloyd's iterations then refine the cuts to single samples: (1) every sample takes the
    nearest centre, i.e. ``x`` is cut at the midpoints ``(mu_i + mu_{i+1}) / 2``; (2) each
    centre moves to the mean of its samples; until no sample changes cluster or
    ``iterations`` are done. A cluster missing from the start (fewer than ``m`` populated
    bins) is seeded at the sample farthest from its own cluster's mean. No step raises the
    objective, so the result is never worse than its start. (softrice's reading: started
    from the log splits' clusters, Lloyd's method cannot fill a cluster the log splits
    leave empty, such as the depth range between a lone near sample and a far group, and
    it stops in local minima; the tests compare both starts against the exact 1-D optimum,
    a dynamic programme over the sorted samples.)

    In one dimension nearest-centre clusters are intervals, so cluster ``i`` is cut out by
    ``C_i`` = its smallest sample depth and ``C_k = z_max``: :func:`partition_index` on these
    splits gives every sample its cluster, and an empty range of depths sits at the end of
    the cascade before it, as in :func:`sdsm_adaptive_splits`. ``k <= m``: fewer clusters
    only when the samples hold fewer than ``m`` distinct depths (or, with ``iterations=0``,
    when fewer than ``m`` of the start's log-depth bins hold samples); a frame of one depth
    is one cascade.

    Parameters
    ----------
    sample_depths, m
        As in :func:`sdsm_adaptive_splits`.
    iterations : int, optional
        Most Lloyd iterations, 0 (the starting clusters) to ``MAX_ITERATIONS``.
    bins : int, optional
        Log-depth histogram bins of the start, 1 to ``MAX_KMEANS_BINS``.

    Returns
    -------
    AdaptiveSplits
        ``splits`` (k + 1,) and ``counts`` (k,) of the ``k <= m`` clusters.

    References
    ----------
    .. [1] A. Lauritzen, M. Salvi and A. Lefohn, "Sample distribution shadow maps", I3D 2011
       (k-means partitioning of the sample distribution).
       https://doi.org/10.1145/1944745.1944761
    .. [2] S. P. Lloyd, "Least squares quantization in PCM", IEEE Trans. Information Theory
       28(2), 1982. https://doi.org/10.1109/TIT.1982.1056489
    .. [3] H. Wang and M. Song, "Ckmeans.1d.dp: optimal k-means clustering in one dimension
       by dynamic programming", The R Journal 3(2), 2011 (the exact 1-D optimum).

    Examples
    --------
    Seven near depths and one far one, three cascades: the adaptive splits share the last
    cascade between the far sample and the 8 m one; k-means gives the far one its own.

    >>> z = [2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 1000.0]
    >>> sdsm_adaptive_splits(z, 3).splits.tolist()
    [2.0, 5.0, 8.0, 1000.0]
    >>> s = sdsm_kmeans_splits(z, 3)
    >>> s.splits.tolist(), s.counts.tolist()
    ([2.0, 5.0, 1000.0, 1000.0000000000001], [3, 4, 1])
    """
    m = _cascade_count(m)
    bins = validation.integer(bins, "bins", 1, MAX_KMEANS_BINS)
    iterations = validation.integer(iterations, "iterations", 0, MAX_ITERATIONS)
    z = _valid_samples(sample_depths)
    z_min, z_max = float(z.min()), float(z.max())
    if z_min == z_max:
        return _adaptive([z_min, z_max], [z.size])
    x = np.log(z)
    labels = _histogram_optimum(z, x, m, bins)
    for _ in range(iterations):
        moved = _nearest_centre(x, _lloyd_centres(x, labels, m))
        if np.array_equal(moved, labels):
            break
        labels = moved
    _, labels = np.unique(labels, return_inverse=True)  # drop empty clusters
    k = int(labels.max()) + 1
    lowest = np.full(k, np.inf)
    np.minimum.at(lowest, labels, z)
    return _adaptive(np.append(lowest, z_max), np.bincount(labels, minlength=k))


def _adaptive(splits: ArrayLike, counts: ArrayLike) -> AdaptiveSplits:
    s = np.array(splits, dtype=np.float64)
    if s[-1] == s[-2]:  # the last cascade has a single depth: close it one float later
        s[-1] = np.nextafter(s[-1], np.inf)
    c = np.array(counts, dtype=np.int64)
    s.setflags(write=False)
    c.setflags(write=False)
    return AdaptiveSplits(s, c)


# ---------------------------------------------------------------------------------------------
# cascade selection


def _valid_splits(splits: ArrayLike) -> np.ndarray:
    s = np.asarray(splits, dtype=np.float64)
    if s.ndim != 1 or not 2 <= s.size <= 128:
        raise ValueError(f"splits must be a 1-D array of 2..128 depths, got shape {s.shape}")
    if not (np.all(np.isfinite(s)) and np.all(np.diff(s) > 0.0)):
        raise ValueError(f"splits must be finite and strictly increasing, got {s.tolist()}")
    return s


def partition_index(view_depth: ArrayLike, splits: ArrayLike) -> np.ndarray:
    """Cascade of every pixel (int8, same shape as ``view_depth``), -1 where NaN or outside.

    Cascade ``i`` holds depths in ``[C_i, C_{i+1})``; the last one also holds ``C_k`` itself,
    so ``[C_0, C_k]`` is covered without gaps or overlaps.

    Parameters
    ----------
    view_depth : array_like
        View depths in metres, any shape (``GBuffer.view_depth``), NaN where empty.
    splits : array_like
        (k + 1,) strictly increasing split depths, 2 to 128 of them.

    Returns
    -------
    numpy.ndarray
        int8 cascade indices of ``view_depth``'s shape, -1 for NaN and for depths outside
        ``[C_0, C_k]``.

    References
    ----------
    .. [1] A. Lauritzen, M. Salvi and A. Lefohn, "Sample distribution shadow maps", I3D 2011
       (each sample uses the partition its depth falls in).
       https://doi.org/10.1145/1944745.1944761

    Examples
    --------
    >>> partition_index([0.5, 1.0, 5.0, 10.0, float("nan")], [1.0, 5.0, 10.0]).tolist()
    [-1, 0, 1, 1, -1]
    """
    s = _valid_splits(splits)
    d = np.asarray(view_depth, dtype=np.float64)
    k = s.size - 1
    i = np.minimum(np.searchsorted(s, d, side="right") - 1, k - 1)
    inside = (d >= s[0]) & (d <= s[-1])  # False for NaN
    return np.where(inside, i, -1).astype(np.int8)
