"""Moment shadow mapping: four power moments per texel and the shadow intensity they bound.

Peters and Klein, "Moment Shadow Mapping", I3D 2015 (docs/techniques.md). A moment shadow
map stores, per texel, the four power moments ``b = (E z, E z^2, E z^3, E z^4)`` of the depths
``z`` (window depth in [0, 1]) that fall into it. Unlike depths, moments can be filtered
(MSAA resolve, Gaussian blur, mipmaps): the filtered ``b`` is the moment vector of the
filtered depth *distribution*. At a fragment of depth ``z_f`` the map gives no depth to
compare with, only ``b``; the technique returns the smallest fraction of occluding mass
``P(z < z_f)`` that is consistent with ``b`` (a sharp lower bound, so it never over-shadows
an exact distribution).

**Shadow intensity, not visibility.** Every function here returns the *shadow intensity*
``s`` in [0, 1]: 0 = lit, 1 = fully shadowed. Visibility is ``1 - s``.

Hamburger 4MSM (depths anywhere on the real line; the three solves of the paper):

1. Solve ``B c = (1, z_f, z_f^2)`` with the Hankel matrix
   ``B = [[1, b1, b2], [b1, b2, b3], [b2, b3, b4]]`` (here by its LDL^T Cholesky
   factorisation, the paper's way: ``d22 = b2 - b1^2`` is the depth variance,
   ``l32 = (b3 - b1 b2) / d22`` and ``d33 = b4 - b2^2 - l32^2 d22``).
2. The roots ``z2 <= z3`` of ``c1 + c2 z + c3 z^2`` and ``z_f`` are the support of the
   *canonical representation* through ``z_f``: the three-point distribution with moments
   ``b`` that has a point at ``z_f``.
3. Its weights solve ``[[1, 1, 1], [z_f, z2, z3], [z_f^2, z2^2, z3^2]] w = (1, b1, b2)``.
4. ``s = sum of w_i over z_i < z_f`` (i = 2, 3).

Hausdorff 4MSM: depths lie in [0, 1]. If ``z2`` and ``z3`` are in [0, 1]
the answer is the Hamburger one; otherwise the canonical representation on [0, 1] is the
four-point distribution on ``{0, z_free, z_f, 1}`` whose free point makes the fourth moment
match: with the node polynomial ``n(z) = z (z - z_f)(z - 1)``,
``z_free = E[z n(z)] / E[n(z)]``, and the weights are ``E[l_k(z)]`` for the Lagrange cubics
``l_k`` of the four nodes. The result is never below the Hamburger bound (fewer admissible
distributions) and still a lower bound of the true fraction. (Derived here from the
canonical representations of index 3 on [0, 1]; an endpoint counts 1/2.) The bias puts mass
exactly at 0 and 1, the ends of [0, 1], so a biased texel of one narrow cluster is close to
the boundary of the [0, 1] moment space, where the bound becomes the exact fraction and
depends on sub-texel detail: Hausdorff reacts to the float32 *storage* of the moments far more
than Hamburger. Its weight at 0 divides by ``z_f z_free``, so just above ``z_f = 0`` rounding
adds about ``eps / z_f``.

Moment bias (the paper's published values, https://doi.org/10.1145/2699276.2699277):
``b' = (1 - alpha) b + alpha (0.5, 0.5, 0.5, 0.5)``, with
``alpha = 3e-5`` for 16-bit storage and 1e-6 to 3e-6 for float32. ``(0.5, 0.5, 0.5, 0.5)`` is
the moment vector of the two-point distribution ``(delta_0 + delta_1) / 2``, so ``b'`` is the
moment vector of the mixture "``1 - alpha`` of the texel, ``alpha`` split between depths 0
and 1". A depth bias ``depth_bias`` is subtracted from ``z_f`` (paper's ``DepthBias``).

16-bit optimized quantization (the paper's published transform):
``b_q = b M + (0.035955884801, 0, 0, 0)``
(``b`` a row vector, ``M`` the published 4x4 matrix), which spreads the moments of depths in
[0, 1] over [0, 1] so 16-bit UNORM storage loses little; decoding is ``(b_q - offset) M^-1``
with ``M^-1`` inverted once in float64.

Arithmetic (float32 as close to float64 arithmetic on the same moments as it can be). The
pivots are differences of nearly equal numbers: with the bias alpha = 3e-5, a one-cluster
texel at window depth 0.9 has ``d22`` about 1e-5 next to ``b2`` about 0.8, so ``b2 - b1^2``
computed the obvious way in float32 keeps two of its seven digits, and ``d33 d22``, a
difference of two products of such differences, none. Three things keep them:

* **Exact products.** The texel's covariances ``b2 - b1^2``, ``b3 - b1 b2``, ``b4 - b2^2``
  are computed with the product exact (Dekker's two-product: ``a b = p + e`` exactly with
  ``p = fl(a b)``, ``e`` from Veltkamp's split of each factor into half-length parts), so
  only the difference is rounded, as a GPU's fused multiply-add does (Dekker 1971).
* **The bias as a mixture.** The biased pivots come from the texel's by the law of total
  covariance, never from rounded biased moments: for
  ``b' = (1 - alpha) texel + alpha (delta_0 + delta_1) / 2``,
  ``Cov'(X, Y) = (1 - alpha) Cov(X, Y) + alpha / 4 + alpha (1 - alpha) (E X - 1/2)(E Y - 1/2)``
  with ``X, Y`` in ``{z, z^2}`` (the bias has means 1/2 and all three covariances 1/4).
* **Centred solve.** Steps 1-3 run in ``u = z - b1``, where ``E u = 0``: the Hankel matrix is
  ``[[1, 0, d22], [0, d22, mu3], [d22, mu3, mu4]]`` with ``lam = mu3 / d22 = l32 - 2 b1``,
  the forward substitution's last entry is ``delta^2 - d22 - lam delta``
  (``delta = z_f - b1``), and the weights are ``(d22 + u1 u2) / ((delta - u1)(delta - u2))``
  and alike: no ``z_f^2 - b2`` of two numbers near 0.8 cancelling to 1e-5. Hausdorff's
  expectations use the central moments by Taylor expansion about ``b1``.

What float32 then still loses is mostly the rounding of the *stored* moments, which no
lookup can undo: ``benchmarks/msm_precision.py`` measures both against float64 and against
the published float32 shader (``tests/peer_msm.py``) on seeded filtered texels, and
``benchmarks/filterable.py --precision-only`` on the sushi bar (figures in
``benchmarks/RESULTS.md``).

Singularity guard (degenerate input), documented with the math:

* ``B`` is positive semi-definite for every distribution and positive definite iff it has at
  least three distinct depths. Fewer distinct depths make ``B`` singular (``d22 = 0`` for a
  point, ``d33 = 0`` for two points). The bias keeps ``B`` regular for any texel with a depth
  inside (0, 1) (the mixture has at least three points); only depths of exactly 0 or 1 stay
  singular, since the mixture then still has only those two points.
* A singular ``B`` is on the boundary of the moment space, where the representing
  distribution is *unique*; the bound is then that distribution's exact fraction below
  ``z_f``, which is also the limit of the regular formula. So instead of clamping pivots:

  - if ``d22 <= tol22 = 4 eps max(b2, tiny)`` (the variance is below the rounding of stored
    moments, about 1.5 eps b2), the distribution is the point ``b1``: ``s = 1`` if
    ``z_f > b1 + sqrt(tol22)`` else 0;
  - else if ``d33 d22 <= tol33 = eps (var2 d22 + (l32 d22)^2)`` (below one rounding unit of
    the two products it is the difference of: not even its sign is known), it is the
    two-point distribution whose nodes are the roots of the second orthogonal polynomial,
    ``u = lam / 2 -+ sqrt(lam^2 / 4 + d22)``, with weight ``w_hi = -u_lo / (u_hi - u_lo)``
    on the upper node. A biased texel has a small ``d33`` but is not singular: calling it two
    points would drop the bias mass at 0 and 1 and move the nodes, so the tolerance is the
    rounding of ``d33 d22`` itself, not of the raw moments it came from;
  - otherwise the regular three-point solve; its quadratic uses the cancellation-free root
    formula, a negative discriminant (rounding) is clamped to 0 and roots are clamped to
    ``|u| <= 1/eps`` (a root going to infinity carries vanishing weight; the weight formula
    then tends to the two-point limit with an error of order eps).

  ``eps`` is the machine epsilon of the compute dtype.
* NaN moments or a NaN ``z_f`` (an empty texel or pixel) give ``s = 0`` (lit). Every result
  is clipped to [0, 1]; no path returns NaN.

``canonical_representation(b, z_p)`` returns the supports and weights of steps 2-3 themselves
(with the same singular-moment guards: one point, two nodes), for expectations
``sum_i w_i f(z_i)`` of other functions than the step (MBVO, ``softrice.obscurance.mbvo``).

Two implementations with the same arithmetic: ``method="numba"`` (a parallel kernel,
``softrice.parallel``, the default and faster one) and ``method="numpy"`` (vectorised over
``(..., 4)``, easier to step through). They share the branch-free steps (each ``@njit``
leaf's ``.py_func`` runs on arrays) and give bit-identical results. Lessons: 10_msm (the
algorithm), 11_msm_filtering (filtered moments), 12_precision (float32 vs. float64, bias,
16-bit quantization).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from softrice import parallel, validation
from softrice.parallel import borrow, claim

METHODS = ("numba", "numpy")

#: Moment bias vector: the moments of (delta_0 + delta_1) / 2.
BIAS_VECTOR = np.array([0.5, 0.5, 0.5, 0.5])

#: Optimized 16-bit quantization (published constants): b_q = b @ QUANT_M + QUANT_OFFSET.
QUANT_M = np.array(
    [
        [-2.07224649, 13.7948857237, 0.105877704, 9.7924062118],
        [32.23703778, -59.4683975703, -1.9077466311, -33.7652110555],
        [-68.571074599, 82.0359750338, 9.3496555107, 47.9456096605],
        [39.3703274134, -35.364903257, -6.6543490743, -23.9728048165],
    ]
)
QUANT_OFFSET = np.array([0.035955884801, 0.0, 0.0, 0.0])
#: Its exact inverse, computed once in float64.
QUANT_M_INV = np.linalg.inv(QUANT_M)
QUANT_LEVELS = 65535


# --------------------------------------------------------------------------- helpers


def _as_moments(b, dtype) -> np.ndarray:
    b = np.asarray(b)
    if b.ndim < 1 or b.shape[-1] != 4:
        raise ValueError(f"b must have shape (..., 4) (four moments), got {b.shape}")
    if not np.issubdtype(b.dtype, np.number):
        raise ValueError(f"b must be numeric, got {b.dtype}")
    return b.astype(dtype, copy=False)


def moments(z, dtype=np.float32) -> np.ndarray:
    """The four power moments ``(z, z^2, z^3, z^4)`` of depths ``z``.

    Parameters
    ----------
    z : array_like
        Window depths, any shape. NaN depths give NaN moments (empty texels, which
        :func:`hamburger` treats as lit).
    dtype : {float32, float64}
        Storage precision: the moments are computed in float64 and rounded once.

    Returns
    -------
    numpy.ndarray
        Shape ``z.shape + (4,)``, in ``dtype``.

    References
    ----------
    Peters and Klein 2015 (module docstring): a moment shadow map stores these per texel.

    Examples
    --------
    >>> moments(0.5)
    array([0.5   , 0.25  , 0.125 , 0.0625], dtype=float32)
    """
    dt = validation.float_type(dtype)
    z = np.asarray(z, dtype=np.float64)
    return np.stack([z, z * z, z * z * z, (z * z) * (z * z)], axis=-1).astype(dt)


def bias_moments(b, alpha: float = 3e-5, dtype=None) -> np.ndarray:
    """Moment bias ``b' = (1 - alpha) b + alpha (0.5, 0.5, 0.5, 0.5)``.

    ``b'`` is the moment vector of the mixture of the texel's distribution (weight
    ``1 - alpha``) with ``(delta_0 + delta_1) / 2`` (weight ``alpha``). :func:`hamburger`,
    :func:`hausdorff` and :func:`canonical_representation` apply the bias themselves (as
    pivots of this mixture, module docstring); this function is for looking at ``b'``.

    Parameters
    ----------
    b : array_like
        Moments, shape ``(..., 4)``.
    alpha : float
        Bias weight in [0, 1]; published values 3e-5 (16-bit storage), 1e-6 .. 3e-6 (float32).
    dtype : {None, float32, float64}
        Result dtype; default ``b``'s float dtype (float64 for other input).

    Returns
    -------
    numpy.ndarray
        The biased moments, shape ``(..., 4)``.

    References
    ----------
    Peters and Klein 2015 (moment bias); Peters 2016, Section 4.1.3 (biasing).

    Examples
    --------
    >>> bias_moments([0.5, 0.25, 0.125, 0.0625], alpha=0.1)
    array([0.5    , 0.275  , 0.1625 , 0.10625])
    """
    alpha = validation.number(alpha, "alpha (moment bias)", 0.0, 1.0)
    b0 = np.asarray(b)
    dt = validation.float_type(
        dtype or (b0.dtype if b0.dtype in (np.float32, np.float64) else "f8")
    )
    b = _as_moments(b0, dt)
    return ((1 - alpha) * b + alpha * BIAS_VECTOR.astype(dt)).astype(dt)


def _prepare(b, z_f, alpha, depth_bias, dtype, method):
    validation.choice(method, "method", METHODS)
    alpha = validation.number(alpha, "alpha (moment bias)", 0.0, 1.0)
    depth_bias = validation.number(depth_bias, "depth_bias")
    b0 = np.asarray(b)
    if dtype is None:
        dtype = b0.dtype if b0.dtype in (np.float32, np.float64) else np.float64
    dt = validation.float_type(dtype)
    b = _as_moments(b0, dt)
    z_f = np.asarray(z_f)
    if not np.issubdtype(z_f.dtype, np.number):
        raise ValueError(f"z_f must be numeric, got {z_f.dtype}")
    z_f = z_f.astype(dt, copy=False)
    try:
        shape = np.broadcast_shapes(b.shape[:-1], z_f.shape)
    except ValueError:
        raise ValueError(
            f"z_f (shape {z_f.shape}) must broadcast against b's leading shape {b.shape[:-1]}"
        ) from None
    b = np.ascontiguousarray(np.broadcast_to(b, (*shape, 4)).reshape(-1, 4))
    z_f = np.ascontiguousarray(np.broadcast_to(z_f, shape).reshape(-1))
    return b, z_f, dt.type(alpha), dt.type(depth_bias), dt, shape


# --------------------------------------------------------------------------- shared arithmetic

# IEEE semantics in the kernels (a division by zero gives inf or NaN, as in NumPy), so the
# leaf functions below run unchanged on scalars (Numba) and on arrays (their .py_func, NumPy).
_JIT = {"cache": True, "error_model": "numpy"}
_LEAF = {**_JIT, "inline": "always"}
POINT, TWO_POINTS, REGULAR = 0, 1, 2  # the three cases of the singularity guard
TOL22 = 4  # a point if d22 <= TOL22 eps b2: the variance is below the moments' rounding
TOL33 = 1  # two points if d33 d22 <= TOL33 eps (var2 d22 + l32d22^2): below its rounding


@njit(**_LEAF)
def _minus_product(c, a, b, split):
    """``c - a b`` with the product exact: ``p = fl(a b)`` and its rounding error ``e``
    (Dekker's two-product with Veltkamp's split ``a = a_hi + a_lo``), then ``(c - p) - e``,
    so only the difference is rounded, as a fused multiply-add does."""
    p = a * b
    t = split * a
    a_hi = t - (t - a)
    a_lo = a - a_hi
    t = split * b
    b_hi = t - (t - b)
    b_lo = b - b_hi
    e = ((a_hi * b_hi - p) + a_hi * b_lo + a_lo * b_hi) + a_lo * b_lo
    return (c - p) - e


@njit(**_LEAF)
def _mixture(m1, m2, v, k, w, alpha, one):
    """Biased mean ``b1`` and pivots ``d22 = Var z``, ``l32d22 = Cov(z, z^2)``,
    ``var2 = Var z^2`` of the mixture ``(1 - alpha) texel + alpha (delta_0 + delta_1) / 2``
    from the texel's mean ``m1``, ``m2`` and covariances ``v, k, w`` (law of total covariance;
    the bias has means 1/2 and Var z = Cov(z, z^2) = Var z^2 = 1/4)."""
    half = one / (one + one)
    keep = one - alpha
    between = alpha * keep
    e1 = m1 - half
    e2 = m2 - half
    quarter = alpha * half * half
    b1 = keep * m1 + alpha * half
    d22 = keep * v + (quarter + between * e1 * e1)
    l32d22 = keep * k + (quarter + between * e1 * e2)
    var2 = keep * w + (quarter + between * e2 * e2)
    return b1, d22, l32d22, var2


@njit(**_LEAF)
def _tolerances(m2, var2, d22, l32d22, eps22, eps33, tiny):
    """The guard's tolerances for ``d22`` and ``d33 d22`` (``eps22 = TOL22 eps``,
    ``eps33 = TOL33 eps``; module docstring)."""
    tol22 = eps22 * (abs(m2) + tiny)
    tol33 = eps33 * (abs(var2) * d22 + l32d22 * l32d22) + tiny
    return tol22, tol33


@njit(**_LEAF)
def _centred_coefficients(delta, y2, d22, lam, d33d22, one):
    """``c`` of ``B_c c = (1, delta, delta^2)``, ``B_c`` the Hankel matrix of ``u = z - b1``
    (LDL^T: ``l31 = d22``, ``l32 = lam``, ``d33 = d33d22 / d22``; ``y2`` the forward
    substitution's last entry)."""
    c2 = y2 * (d22 / d33d22)
    c1 = delta / d22 - lam * c2
    c0 = one - d22 * c2
    return c0, c1, c2


@njit(**_LEAF)
def _roots(c0, c1, c2, one, eps):
    """Roots ``u1 <= u2`` of ``c0 + c1 u + c2 u^2`` (cancellation-free form; a negative
    discriminant from rounding counts as 0; roots clamped to ``|u| <= 1/eps``)."""
    two = one + one
    big = one / eps
    disc = np.maximum(c1 * c1 - two * two * c0 * c2, one - one)
    q = -(c1 + np.copysign(np.sqrt(disc), c1)) / two
    ra = np.minimum(np.maximum(q / c2, -big), big)
    rb = np.minimum(np.maximum(c0 / q, -big), big)
    return np.minimum(ra, rb), np.maximum(ra, rb)


@njit(**_LEAF)
def _lagrange_weights(delta, u1, u2, d22):
    """Weights of the supports ``(delta, u1, u2)`` (``u = z - b1``, so ``E u = 0``,
    ``E u^2 = d22``): ``w_k = E[prod_(m != k) (u - u_m)] / prod_(m != k) (u_k - u_m)``."""
    w0 = (d22 + u1 * u2) / ((delta - u1) * (delta - u2))
    w1 = (d22 + delta * u2) / ((u1 - delta) * (u1 - u2))
    w2 = (d22 + delta * u1) / ((u2 - delta) * (u2 - u1))
    return w0, w1, w2


@njit(**_LEAF)
def _two_point_nodes(d22, lam, one):
    """Nodes ``u_lo < u_hi`` (``u = z - b1``) of the two-point distribution with variance
    ``d22`` and ``Cov(z, z^2) / Var z - 2 b1 = lam``, and the upper node's weight."""
    m = lam / (one + one)
    r = np.sqrt(m * m + d22)
    u_lo, u_hi = m - r, m + r
    return u_lo, u_hi, np.minimum(np.maximum(-u_lo / (u_hi - u_lo), one - one), one)


@njit(**_LEAF)
def _four_point(b1, delta, zf, d22, lam, d33, one):
    """Hausdorff's four points ``{0, z_free, zf, 1}``: ``z_free = E[z n(z)] / E[n(z)]`` with
    ``n(z) = z (z - zf)(z - 1)`` and the weights at 0 and at ``z_free``. Expectations by
    Taylor expansion about the mean ``b1`` with the central moments ``mu2 = d22``,
    ``mu3 = lam d22``, ``mu4 = d33 + d22^2 + lam^2 d22`` (no cancellation of raw moments)."""
    s, f = b1, zf
    two = one + one
    three = two + one
    mu2 = d22
    mu3 = lam * d22
    mu4 = d33 + d22 * d22 + lam * mu3
    n_s = s * delta * (one - s)  # n(s), with s - zf = -delta
    den = n_s + (three * s - one - f) * mu2 + mu3  # E n(z)
    p2 = (two * three) * s * s - three * (one + f) * s + f  # p''(s) / 2, p(z) = z n(z)
    num = s * n_s + p2 * mu2 + (two * two * s - one - f) * mu3 + mu4  # E[z n(z)]
    zfr = num / den
    # w_0 = E[(z - zfr)(z - zf)(z - 1)] / ((0 - zfr)(0 - zf)(0 - 1))
    e_r = (s - zfr) * delta * (one - s) + (three * s - (zfr + f + one)) * mu2 + mu3
    w0 = e_r / (-(zfr * f))
    w_free = den / (zfr * (zfr - f) * (zfr - one))
    return zfr, w0, w_free


# --------------------------------------------------------------------------- numba kernels


@njit(**_LEAF)
def _setup(m1, m2, m3, m4, zf, alpha, c):
    """The guard's case and what every case needs: ``(case, b1, delta = zf - b1, d22, lam,
    d33d22, tol22)`` for raw texel moments ``m1..m4`` under the bias ``alpha``; ``c`` the
    dtype's constants (:func:`_constants`)."""
    one, eps, tiny, split, eps22, eps33 = c
    v = _minus_product(m2, m1, m1, split)
    k = _minus_product(m3, m1, m2, split)
    w = _minus_product(m4, m2, m2, split)
    b1, d22, l32d22, var2 = _mixture(m1, m2, v, k, w, alpha, one)
    d33d22 = _minus_product(var2 * d22, l32d22, l32d22, split)
    tol22, tol33 = _tolerances(m2, var2, d22, l32d22, eps22, eps33, tiny)
    lam = l32d22 / d22 - (b1 + b1)
    case = POINT if d22 <= tol22 else (TWO_POINTS if d33d22 <= tol33 else REGULAR)
    return case, b1, zf - b1, d22, lam, d33d22, tol22


@njit(**_LEAF)
def _support(delta, d22, lam, d33d22, c):
    """The other two supports ``u1 <= u2`` (``u = z - b1``) of the canonical representation
    through ``delta``."""
    one, eps, _, split, _, _ = c
    y2 = -_minus_product(d22, delta, delta - lam, split)  # delta^2 - d22 - lam delta
    c0, c1, c2 = _centred_coefficients(delta, y2, d22, lam, d33d22, one)
    return _roots(c0, c1, c2, one, eps)


@njit(**_JIT)
def _ham_scalar(m1, m2, m3, m4, zf, alpha, c):
    """Hamburger shadow intensity of raw moments m1..m4 (biased here) at zf; one dtype."""
    one = c[0]
    zero = one - one
    case, b1, delta, d22, lam, d33d22, tol22 = _setup(m1, m2, m3, m4, zf, alpha, c)
    if case == POINT:
        return one if delta > np.sqrt(tol22) else zero
    if case == TWO_POINTS:
        u_lo, u_hi, w_hi = _two_point_nodes(d22, lam, one)
        s = zero
        if u_lo < delta:
            s += one - w_hi
        if u_hi < delta:
            s += w_hi
        return s
    u1, u2 = _support(delta, d22, lam, d33d22, c)
    w0, w1, _ = _lagrange_weights(delta, u1, u2, d22)
    if u2 < delta:
        s = one - w0
    elif u1 < delta:
        s = w1
    else:
        s = zero
    if not (s == s):  # last resort, unreachable for finite input: the point-mass answer
        s = one if delta > zero else zero
    return min(max(s, zero), one)


@njit(**_JIT)
def _hausdorff_scalar(m1, m2, m3, m4, zf, alpha, c):
    one, eps = c[0], c[1]
    zero = one - one
    s_ham = _ham_scalar(m1, m2, m3, m4, zf, alpha, c)
    if zf <= zero:
        return zero
    if zf >= one:
        return s_ham
    case, b1, delta, d22, lam, d33d22, _ = _setup(m1, m2, m3, m4, zf, alpha, c)
    if case != REGULAR:
        return s_ham
    u1, u2 = _support(delta, d22, lam, d33d22, c)
    if b1 + u1 >= zero and b1 + u2 <= one:
        return s_ham
    zfr, w0, w_free = _four_point(b1, delta, zf, d22, lam, d33d22 / d22, one)
    if not (zfr > zero and zfr < one) or abs(zfr - zf) <= eps:
        return s_ham
    s = w0 + w_free if zfr < zf else w0
    if not (s == s):
        return s_ham
    return min(max(s, zero), one)


#: Texels (or pixels) per block the parallel kernels claim.
_BLOCK = 4096


@njit(**parallel.KERNEL)
def _kernel(queue, b, z_f, alpha, depth_bias, c, hausdorff, out):
    """The shadow intensity of every fragment into ``out``, blocks of ``_BLOCK`` fragments
    claimed from ``queue`` (``parallel.run``)."""
    b, z_f, out = borrow(b), borrow(z_f), borrow(out)
    n = z_f.shape[0]
    while True:
        start = claim(queue) * _BLOCK
        if start >= n:
            return
        for i in range(start, min(start + _BLOCK, n)):
            m1, m2, m3, m4 = b[i, 0], b[i, 1], b[i, 2], b[i, 3]
            zf = z_f[i] - depth_bias
            if not (m1 == m1 and m2 == m2 and m3 == m3 and m4 == m4 and zf == zf):
                out[i] = c[0] - c[0]  # an empty texel or pixel: lit
            elif hausdorff:
                out[i] = _hausdorff_scalar(m1, m2, m3, m4, zf, alpha, c)
            else:
                out[i] = _ham_scalar(m1, m2, m3, m4, zf, alpha, c)


@njit(**_LEAF)
def _canonical_scalar(m1, m2, m3, m4, zp, alpha, c, out_z, out_w):
    """Canonical representation through zp of raw moments m1..m4 (biased here): supports
    ``out_z = (zp, z1, z2)`` (z1 <= z2) and weights ``out_w``; singular cases as in
    :func:`_ham_scalar` (a point: weight 1 on b1; two points: the two nodes)."""
    one = c[0]
    zero = one - one
    case, b1, delta, d22, lam, d33d22, _ = _setup(m1, m2, m3, m4, zp, alpha, c)
    out_z[0] = zp
    out_w[0] = zero
    if case == TWO_POINTS:
        u_lo, u_hi, w_hi = _two_point_nodes(d22, lam, one)
        out_z[1], out_z[2] = b1 + u_lo, b1 + u_hi
        out_w[1], out_w[2] = one - w_hi, w_hi
        return
    if case == REGULAR:
        u1, u2 = _support(delta, d22, lam, d33d22, c)
        w0, w1, w2 = _lagrange_weights(delta, u1, u2, d22)
        if w0 == w0 and w1 == w1 and w2 == w2:  # else unreachable for finite input
            out_z[1], out_z[2] = b1 + u1, b1 + u2
            out_w[0] = min(max(w0, zero), one)
            out_w[1] = min(max(w1, zero), one)
            out_w[2] = min(max(w2, zero), one)
            return
    out_z[1], out_z[2] = b1, b1  # a single point at b1
    out_w[1], out_w[2] = one, zero


@njit(**parallel.KERNEL)
def _canonical_kernel(queue, b, z_p, alpha, c, out_z, out_w):
    """The canonical representation of every texel into ``out_z`` and ``out_w``, blocks of
    ``_BLOCK`` texels claimed from ``queue`` (``parallel.run``)."""
    b, z_p = borrow(b), borrow(z_p)
    out_z, out_w = borrow(out_z), borrow(out_w)
    n = z_p.shape[0]
    while True:
        start = claim(queue) * _BLOCK
        if start >= n:
            return
        for i in range(start, min(start + _BLOCK, n)):
            m1, m2, m3, m4 = b[i, 0], b[i, 1], b[i, 2], b[i, 3]
            zp = z_p[i]
            if not (m1 == m1 and m2 == m2 and m3 == m3 and m4 == m4 and zp == zp):
                for k in range(3):
                    out_z[i, k] = np.nan
                    out_w[i, k] = np.nan
                continue
            _canonical_scalar(m1, m2, m3, m4, zp, alpha, c, out_z[i], out_w[i])


# --------------------------------------------------------------------------- numpy path


def _setup_numpy(m, zf, alpha, c):
    """:func:`_setup` vectorised over rows of raw moments ``m`` (N, 4)."""
    one, eps, tiny, split, eps22, eps33 = c
    m1, m2, m3, m4 = (m[:, k] for k in range(4))
    minus_product = _minus_product.py_func
    v = minus_product(m2, m1, m1, split)
    k = minus_product(m3, m1, m2, split)
    w = minus_product(m4, m2, m2, split)
    b1, d22, l32d22, var2 = _mixture.py_func(m1, m2, v, k, w, alpha, one)
    d33d22 = minus_product(var2 * d22, l32d22, l32d22, split)
    tol22, tol33 = _tolerances.py_func(m2, var2, d22, l32d22, eps22, eps33, tiny)
    lam = l32d22 / d22 - (b1 + b1)
    case = np.where(d22 <= tol22, POINT, np.where(d33d22 <= tol33, TWO_POINTS, REGULAR))
    return case, b1, zf - b1, d22, lam, d33d22, tol22


def _support_numpy(delta, d22, lam, d33d22, c):
    one, eps, _, split, _, _ = c
    y2 = -_minus_product.py_func(d22, delta, delta - lam, split)
    c0, c1, c2 = _centred_coefficients.py_func(delta, y2, d22, lam, d33d22, one)
    return _roots.py_func(c0, c1, c2, one, eps)


def _ham_numpy(m, zf, alpha, c):
    """Vectorised Hamburger; returns s and the pieces Hausdorff reuses. Same arithmetic as
    :func:`_ham_scalar`."""
    one = c[0]
    zero = one - one
    case, b1, delta, d22, lam, d33d22, tol22 = _setup_numpy(m, zf, alpha, c)
    s_point = np.where(delta > np.sqrt(tol22), one, zero)
    u_lo, u_hi, w_hi = _two_point_nodes.py_func(d22, lam, one)
    s_two = np.where(u_lo < delta, one - w_hi, zero) + np.where(u_hi < delta, w_hi, zero)
    u1, u2 = _support_numpy(delta, d22, lam, d33d22, c)
    w0, w1, _ = _lagrange_weights.py_func(delta, u1, u2, d22)
    s3 = np.where(u2 < delta, one - w0, np.where(u1 < delta, w1, zero))
    s3 = np.where(np.isnan(s3), np.where(delta > zero, one, zero), s3)
    s = np.where(case == POINT, s_point, np.where(case == TWO_POINTS, s_two, s3))
    return np.clip(s, zero, one), (case, b1, delta, d22, lam, d33d22, u1, u2)


def _hausdorff_numpy(m, zf, alpha, c):
    one, eps = c[0], c[1]
    zero = one - one
    s_ham, (case, b1, delta, d22, lam, d33d22, u1, u2) = _ham_numpy(m, zf, alpha, c)
    outside = (case == REGULAR) & ~((b1 + u1 >= zero) & (b1 + u2 <= one))
    outside &= (zf > zero) & (zf < one)
    zfr, w0, w_free = _four_point.py_func(b1, delta, zf, d22, lam, d33d22 / d22, one)
    s4 = w0 + np.where(zfr < zf, w_free, zero)
    ok = outside & (zfr > zero) & (zfr < one) & (np.abs(zfr - zf) > eps) & ~np.isnan(s4)
    s = np.where(ok, np.clip(s4, zero, one), s_ham)
    return np.where(zf <= zero, zero, s)


def _constants(dt: np.dtype) -> tuple:
    """``(one, eps, tiny, split, TOL22 eps, TOL33 eps)`` in dtype ``dt``; ``split`` is
    Veltkamp's splitter ``2^ceil(p / 2) + 1`` for ``p`` significand bits (4097 in float32)."""
    info = np.finfo(dt)
    split = 2.0 ** ((info.nmant + 2) // 2) + 1.0
    values = (1.0, info.eps, info.tiny, split, TOL22 * info.eps, TOL33 * info.eps)
    return tuple(dt.type(v) for v in values)


def _run(b, z_f, alpha, depth_bias, dtype, method, hausdorff):
    b, z_f, alpha, depth_bias, dt, shape = _prepare(b, z_f, alpha, depth_bias, dtype, method)
    c = _constants(dt)
    if method == "numba":
        out = np.empty(z_f.shape[0], dtype=dt)
        parallel.run(_kernel, b, z_f, alpha, depth_bias, c, hausdorff, out)
        return out.reshape(shape)
    nan = np.isnan(b).any(axis=-1) | np.isnan(z_f)
    half = dt.type(0.5)
    m = np.where(nan[:, None], half, b).astype(dt)
    zf = np.where(nan, half, z_f - depth_bias).astype(dt)
    with np.errstate(all="ignore"):
        s = (_hausdorff_numpy if hausdorff else lambda *a: _ham_numpy(*a)[0])(m, zf, alpha, c)
    return np.where(nan, dt.type(0), s).astype(dt).reshape(shape)


# --------------------------------------------------------------------------- public API


def hamburger(
    b,
    z_f,
    alpha: float = 3e-5,
    depth_bias: float = 0.0,
    dtype=None,
    method: str = "numba",
) -> np.ndarray:
    """Hamburger 4MSM **shadow intensity**: the sharpest lower bound of the fraction of depth
    mass in front of ``z_f`` that four moments allow, depths anywhere on the real line.

    Steps 1-4 of the module docstring (LDL^T solve of ``B c = (1, z_f, z_f^2)``, the roots of
    ``c1 + c2 z + c3 z^2``, the weights of the canonical representation), computed about the
    mean with exact products; singular Hankel matrices as in the module docstring.

    Parameters
    ----------
    b : array_like
        Unbiased moments ``(..., 4)``; the bias ``alpha`` is applied here.
    z_f : array_like
        Fragment window depths, broadcasting against ``b[..., 0]``.
    alpha : float
        Moment bias in [0, 1] (3e-5 as published for 16-bit storage).
    depth_bias : float
        Subtracted from ``z_f`` (the paper's ``DepthBias``).
    dtype : {None, float32, float64}
        Compute precision; default ``b``'s float dtype (float64 for other input).
    method : {"numba", "numpy"}
        A parallel kernel or the vectorised NumPy steps; bit-identical results.

    Returns
    -------
    numpy.ndarray
        ``s`` in [0, 1] (0 = lit, 1 = shadowed; visibility is ``1 - s``), shape
        ``broadcast(b.shape[:-1], z_f.shape)``, in ``dtype``. NaN in ``b`` or ``z_f`` gives 0.

    References
    ----------
    .. [1] C. Peters and R. Klein, "Moment Shadow Mapping", Proc. I3D 2015, 7-14
       (Section 4.1: the algorithm for Problem 1 on the real line).
    .. [2] C. Peters, "Moment-Based Methods for Real-Time Shadows and Fast Transient
       Imaging", dissertation, Bonn 2016, Section 4.1 (algorithm, implementation, biasing).

    Examples
    --------
    Three equally weighted depths; the true fractions in front of 0.1, 0.6, 0.9 are 0, 2/3, 1:

    >>> b = moments([0.2, 0.5, 0.8], np.float64).mean(axis=0)
    >>> hamburger(b, [0.1, 0.6, 0.9], alpha=0.0).round(4)
    array([0.    , 0.3965, 0.8916])
    """
    return _run(b, z_f, alpha, depth_bias, dtype, method, hausdorff=False)


def hausdorff(
    b,
    z_f,
    alpha: float = 3e-5,
    depth_bias: float = 0.0,
    dtype=None,
    method: str = "numba",
) -> np.ndarray:
    """Hausdorff 4MSM **shadow intensity**: like :func:`hamburger`, but using that depths lie
    in [0, 1].

    When the Hamburger support leaves [0, 1], the bound comes from the four-point
    distribution on ``{0, z_free, z_f, 1}`` (module docstring). Never below the Hamburger
    bound and still a lower bound of the true fraction.

    Parameters
    ----------
    b : array_like
        Unbiased moments ``(..., 4)`` of depths in [0, 1]; the bias ``alpha`` is applied here.
    z_f, alpha, depth_bias, dtype, method
        As in :func:`hamburger`.

    Returns
    -------
    numpy.ndarray
        ``s`` in [0, 1] (0 = lit). ``z_f <= 0`` gives 0; ``z_f >= 1`` and the degenerate
        cases give the Hamburger answer, which is also a valid (looser) lower bound.

    References
    ----------
    Peters and Klein 2015 (Problem 1 on I = [0, 1]: Hausdorff 4MSM; citations in
    :func:`hamburger`); M. G. Krein and A. A. Nudelman, "The Markov Moment Problem and
    Extremal Problems", AMS 1977 (canonical representations on an interval).

    Examples
    --------
    Depths 0.05, 0.5, 0.95 with weights 0.45, 0.1, 0.45; 0.45 of the mass is in front of 0.1:

    >>> b = moments([0.05, 0.5, 0.95], np.float64).T @ [0.45, 0.1, 0.45]
    >>> [float(f(b, 0.1, alpha=0.0).round(4)) for f in (hamburger, hausdorff)]
    [0.0164, 0.1532]
    """
    return _run(b, z_f, alpha, depth_bias, dtype, method, hausdorff=True)


def canonical_representation(
    b, z_p, *, alpha: float = 3e-5, dtype=None
) -> tuple[np.ndarray, np.ndarray]:
    """The canonical three-point representation through ``z_p`` of moments ``b`` (biased
    here by ``alpha`` as :func:`hamburger` does): steps 1-3 of the module docstring.

    Used by MBVO (``softrice.obscurance.mbvo``) to take expectations
    ``E f = sum_i w_i f(z_i)``. Same arithmetic and singularity guard as :func:`hamburger`.

    Parameters
    ----------
    b : array_like
        Unbiased moments ``(..., 4)``.
    z_p : array_like
        The pinned support point, broadcasting against ``b[..., 0]``.
    alpha : float
        Moment bias in [0, 1].
    dtype : {None, float32, float64}
        Compute precision; default ``b``'s float dtype (float64 for other input).

    Returns
    -------
    z : numpy.ndarray
        Supports, shape ``broadcast(b.shape[:-1], z_p.shape) + (3,)``: ``z[..., 0] = z_p``,
        ``z[..., 1] <= z[..., 2]``.
    w : numpy.ndarray
        Weights ``w >= 0`` with ``sum_i w_i z_i^j = b'_j`` for j = 0..4 (the biased moments).
        A single point gives ``z = (z_p, b1, b1)``, ``w = (0, 1, 0)``; two points give the two
        nodes with ``w[..., 0] = 0``. NaN in ``b`` or ``z_p`` gives NaN supports and weights.

    References
    ----------
    Peters and Klein 2015, Section 4.1; Peters 2016, Section 4.1 (citations in
    :func:`hamburger`).

    Examples
    --------
    Three depths, pinned at one of them, recover themselves:

    >>> b = moments([0.2, 0.5, 0.8], np.float64).mean(axis=0)
    >>> z, w = canonical_representation(b, 0.5, alpha=0.0)
    >>> z.round(4), w.round(4)
    (array([0.5, 0.2, 0.8]), array([0.3333, 0.3333, 0.3333]))
    """
    b, z_p, alpha, _, dt, shape = _prepare(b, z_p, alpha, 0.0, dtype, "numba")
    out_z = np.empty((z_p.shape[0], 3), dtype=dt)
    out_w = np.empty((z_p.shape[0], 3), dtype=dt)
    parallel.run(_canonical_kernel, b, z_p, alpha, _constants(dt), out_z, out_w)
    return out_z.reshape(*shape, 3), out_w.reshape(*shape, 3)


def quantize(b) -> np.ndarray:
    """Optimized 16-bit moment storage: ``b_q = b M + offset``, rounded to 65536 UNORM levels.

    Moments of depths in [0, 1] map into [0, 1] (to within 1e-7: channel 2 dips slightly
    below 0); anything outside is clipped (saturated) as UNORM storage would.

    Parameters
    ----------
    b : array_like
        Moments ``(..., 4)``.

    Returns
    -------
    numpy.ndarray
        **uint16** levels ``(..., 4)``; level ``k`` means ``k / 65535``.

    References
    ----------
    Peters and Klein 2015 (optimized quantization); Peters 2016, Section 4.1.4.

    Examples
    --------
    >>> quantize(moments(0.5, np.float64))
    array([62150,  4885, 21549, 62245], dtype=uint16)
    """
    b = _as_moments(b, np.float64)
    bq = b @ QUANT_M + QUANT_OFFSET
    return np.rint(np.clip(bq, 0.0, 1.0) * QUANT_LEVELS).astype(np.uint16)


def dequantize(q, dtype=np.float32) -> np.ndarray:
    """Inverse of :func:`quantize`: ``b = (b_q - offset) M^-1``.

    The exact inverse of the affine map, evaluated in float64 and rounded once to ``dtype``.

    Parameters
    ----------
    q : array_like
        uint16 levels ``(..., 4)``, or floats already in UNORM scale [0, 1].
    dtype : {float32, float64}
        Result dtype.

    Returns
    -------
    numpy.ndarray
        Moments ``(..., 4)``.

    References
    ----------
    Peters and Klein 2015 (optimized quantization); Peters 2016, Section 4.1.4.

    Examples
    --------
    >>> dequantize(quantize(moments(0.5, np.float64)), np.float64).round(4)
    array([0.5   , 0.25  , 0.125 , 0.0625])
    """
    dt = validation.float_type(dtype)
    q = np.asarray(q)
    if q.ndim < 1 or q.shape[-1] != 4:
        raise ValueError(f"q must have shape (..., 4), got {q.shape}")
    if q.dtype == np.uint16:
        bq = q.astype(np.float64) / QUANT_LEVELS
    elif np.issubdtype(q.dtype, np.floating):
        bq = q.astype(np.float64)
    else:
        raise ValueError(f"q must be uint16 levels or floats in [0, 1], got {q.dtype}")
    return ((bq - QUANT_OFFSET) @ QUANT_M_INV).astype(dt)
