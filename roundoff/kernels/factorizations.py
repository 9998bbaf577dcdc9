"""Kahan's factorizations of triangle area and tetrahedron volume, and their
naive counterparts (Heron's formula; Cayley–Menger determinants).

References
----------
W. Kahan, "Miscalculating Area and Angles of a Needle-like Triangle" (1999/2014).
W. Kahan, "What has the Volume of a Tetrahedron to do with Computer
Programming Languages?" (2012).
S. Boldo, "How to compute the area of a triangle: a formal revisit",
ARITH 21 (2013), HAL hal-00790071: relative error of the sorted formula
about 4.75·2^-53 in binary64 without underflow.

Every function is vectorised, evaluates in the dtype of its (float32 or
float64) arguments, and keeps Kahan's parentheses exactly as written: they
are what makes the formulas accurate.
"""

from __future__ import annotations

from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from roundoff.kernels.cayley_menger import cm_tetrahedron

FloatArray = npt.NDArray[np.floating[Any]]


def _float_arrays(*xs: Any) -> list[FloatArray]:
    # Python scalars stay weak (NEP 50): float32 arrays with a literal 2.0 stay float32.
    raw = [x if isinstance(x, (int, float)) else np.asarray(x) for x in xs]
    arrays = [np.asarray(x) for x in xs]
    dt = np.result_type(*raw)
    if not np.issubdtype(dt, np.floating):
        dt = np.dtype(np.float64)
    return [np.asarray(a, dtype=dt) for a in np.broadcast_arrays(*arrays)]


def sort3(x: FloatArray, y: FloatArray, z: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Elementwise sort of three arrays.

    Parameters
    ----------
    x, y, z : ndarray
        One float dtype, broadcastable.

    Returns
    -------
    tuple of ndarray
        (largest, middle, smallest).
    """
    hi_xy, lo_xy = np.maximum(x, y), np.minimum(x, y)
    a = np.maximum(hi_xy, z)
    c = np.minimum(lo_xy, z)
    b = np.maximum(lo_xy, np.minimum(hi_xy, z))
    return a, b, c


def triangle_16_area_squared(a: FloatArray, b: FloatArray, c: FloatArray) -> FloatArray:
    """Signed 16 A² by Kahan's sorted, parenthesised Heron formula.

    The value is negative where the lengths violate the triangle inequality: it is
    then the Cayley–Menger value 2a²b² + 2b²c² + 2c²a² - a⁴ - b⁴ - c⁴, which
    trilateration needs signed (identity (8) with inconsistent ranges).

    Parameters
    ----------
    a, b, c : ndarray
        Edge lengths in any order, one float dtype.

    Returns
    -------
    ndarray
        16 A² in that dtype.
    """
    a, b, c = sort3(a, b, c)
    # Kahan: 16 A² = (a + (b + c)) (c - (a - b)) (c + (a - b)) (a + (b - c)), a ≥ b ≥ c.
    return (a + (b + c)) * (c - (a - b)) * (c + (a - b)) * (a + (b - c))


def triangle_area(a: Any, b: Any, c: Any) -> FloatArray:
    """Area of a triangle from its edge lengths by Kahan's stable Heron formula.

    Parameters
    ----------
    a, b, c : array-like
        Edge lengths in any order and any unit; they broadcast.

    Returns
    -------
    ndarray
        The area (float32 in, float32 out); NaN where the lengths form no triangle
        or are negative.

    Examples
    --------
    >>> float(triangle_area(3.0, 4.0, 5.0))
    6.0
    """
    a, b, c = _float_arrays(a, b, c)
    with np.errstate(invalid="ignore"):
        p = triangle_16_area_squared(a, b, c)
        bad = (p < 0) | (np.minimum(np.minimum(a, b), c) < 0)
        area = np.sqrt(np.where(bad, np.nan, p)) * 0.25
    return area


def heron_area(a: Any, b: Any, c: Any) -> FloatArray:
    """Area by the textbook Heron formula sqrt(s (s-a)(s-b)(s-c)), s = (a+b+c)/2.

    The naive counterpart of :func:`triangle_area`: it loses most digits on
    needles and caps.

    Parameters
    ----------
    a, b, c : array-like
        Edge lengths; they broadcast.

    Returns
    -------
    ndarray
        The area; NaN where the lengths form no triangle.
    """
    a, b, c = _float_arrays(a, b, c)
    s = (a + b + c) * 0.5
    with np.errstate(invalid="ignore"):
        return np.sqrt(s * (s - a) * (s - b) * (s - c))


def facial_difference(a: FloatArray, b: FloatArray, c: FloatArray) -> FloatArray:
    """a - b + c for a face with edges a, b, c, as (max(a, c) - b) + min(a, c).

    Subtracting the middle-role edge from the larger of the other two first is
    Kahan's prescription: it is exact where cancellation is severe.

    Parameters
    ----------
    a, b, c : ndarray
        Edge lengths of one face, one float dtype.

    Returns
    -------
    ndarray
        The facial difference (negative where the face is no triangle).
    """
    return (np.maximum(a, c) - b) + np.minimum(a, c)


# Vertices 0..3; the six edges in the order e01, e02, e03, e12, e13, e23.
# For apex D = k, the base vertices A, B, C are the other three in increasing
# order, and (U, V, W, u, v, w) = (|BC|, |CA|, |AB|, |AD|, |BD|, |CD|).
_LABELS = np.array(
    [
        # U    V    W    u    v    w
        [5, 4, 3, 0, 1, 2],  # apex 0, base (1, 2, 3)
        [5, 2, 1, 0, 3, 4],  # apex 1, base (0, 2, 3)
        [4, 2, 0, 1, 3, 5],  # apex 2, base (0, 1, 3)
        [3, 1, 0, 2, 4, 5],  # apex 3, base (0, 1, 2)
    ]
)
# The four faces (as edge indices) and the lowest vertex of each: choosing
# that vertex as apex makes the face's facial differences among those used.
_FACES = np.array([[0, 1, 3], [0, 2, 4], [1, 2, 5], [3, 4, 5]])  # 012, 013, 023, 123
_FACE_APEX = np.array([0, 0, 0, 1])


def _all_facial_differences(edges: FloatArray) -> FloatArray:
    """(N, 12): the three facial differences of each of the four faces."""
    out = []
    for f in _FACES:
        a, b, c = edges[:, f[0]], edges[:, f[1]], edges[:, f[2]]
        out += [facial_difference(b, a, c), facial_difference(a, b, c), facial_difference(a, c, b)]
    return np.stack(out, axis=1)


def tetrahedron_kahan_factors(
    u: FloatArray,
    v: FloatArray,
    w: FloatArray,
    U: FloatArray,
    V: FloatArray,
    W: FloatArray,
    apex: Literal["stable", "first"] = "stable",
) -> tuple[FloatArray, FloatArray, npt.NDArray[np.bool_]]:
    """Kahan's tetrahedron evaluation, exposing its pieces.

    Parameters
    ----------
    u, v, w, U, V, W : ndarray
        The six edge lengths in the order of :func:`tetrahedron_volume`.
    apex : {"stable", "first"}
        The relabelling rule (see :func:`tetrahedron_volume`).

    Returns
    -------
    P : ndarray
        (ξ+η+ζ-λ)(λ+ξ+η-ζ)(η+ζ+λ-ξ)(ζ+λ+ξ-η) = (192 uvw V)², signed: negative when
        the six lengths form four valid triangles but no real tetrahedron.
    uvw : ndarray
        The product of the apex edges of the labelling used.
    ok : ndarray of bool
        False where a facial difference is negative (a face is no triangle: P is
        NaN there).
    """
    # Edge order e01..e23 for vertices A=0, B=1, C=2, D=3 of the given labelling.
    edges = np.stack([W, V, u, U, v, w], axis=1)
    if apex == "stable":
        # Kahan: the smallest of the 12 facial differences must be among the 9 used.
        face = np.argmin(_all_facial_differences(edges), axis=1) // 3
        labels = _LABELS[_FACE_APEX[face]]
    elif apex == "first":
        labels = np.broadcast_to(_LABELS[3], (edges.shape[0], 6))
    else:
        raise ValueError(f"apex must be 'stable' or 'first', got {apex!r}")
    e = np.take_along_axis(edges, labels, axis=1)
    U, V, W, u, v, w = (e[:, i] for i in range(6))

    # Facial differences of the three faces through the apex, each with the
    # edge in the subtracted role named first in Kahan's formulas.
    X = facial_difference(w, U, v) * (U + v + w)
    x = facial_difference(U, v, w) * facial_difference(v, w, U)
    Y = facial_difference(u, V, w) * (V + w + u)
    y = facial_difference(V, w, u) * facial_difference(w, u, V)
    Z = facial_difference(v, W, u) * (W + u + v)
    z = facial_difference(W, u, v) * facial_difference(u, v, W)
    ok = (np.minimum(np.minimum(x, y), z) >= 0) & (np.minimum(np.minimum(X, Y), Z) >= 0)
    with np.errstate(invalid="ignore"):
        xi = np.sqrt(x * Y * Z)
        eta = np.sqrt(y * Z * X)
        zeta = np.sqrt(z * X * Y)
        lam = np.sqrt(x * y * z)
    P = (
        (xi + eta + zeta - lam)
        * (lam + xi + eta - zeta)
        * (eta + zeta + lam - xi)
        * (zeta + lam + xi - eta)
    )
    return P, u * v * w, ok


def tetrahedron_volume(
    u: Any, v: Any, w: Any, U: Any, V: Any, W: Any, *, apex: Literal["stable", "first"] = "stable"
) -> FloatArray:
    """Volume of a tetrahedron from its six edge lengths, by Kahan's formula.

    ``apex="stable"`` (default) relabels each tetrahedron so that the smallest
    facial difference is among those used (Kahan's condition for accuracy);
    ``apex="first"`` keeps D as the apex, as most shipped code does.

    Parameters
    ----------
    u, v, w : array-like
        The edges meeting at one vertex D (|AD|, |BD|, |CD|); for trilateration
        r1, r2, r3.
    U, V, W : array-like
        The edges opposite them (U = |BC|, V = |CA|, W = |AB|); for trilateration
        |p2p3|, |p1p3|, |p1p2|.
    apex : {"stable", "first"}
        The relabelling rule.

    Returns
    -------
    ndarray
        The volume, in the inputs' dtype; NaN where the lengths form no real
        tetrahedron.
    """
    arrays = [a.ravel() for a in _float_arrays(u, v, w, U, V, W)]
    shape = np.broadcast_shapes(*(np.shape(a) for a in (u, v, w, U, V, W)))
    with np.errstate(invalid="ignore", divide="ignore"):
        P, uvw, ok = tetrahedron_kahan_factors(
            arrays[0], arrays[1], arrays[2], arrays[3], arrays[4], arrays[5], apex=apex
        )
        vol = np.sqrt(np.where(ok & (P >= 0), P, np.nan)) / (uvw * 192)
    return vol.reshape(shape)


def tetrahedron_volume_cayley_menger(u: Any, v: Any, w: Any, U: Any, V: Any, W: Any) -> FloatArray:
    """Volume from the Cayley–Menger determinant by cofactor expansion (naive).

    Parameters
    ----------
    u, v, w, U, V, W : array-like
        The six edge lengths in the order of :func:`tetrahedron_volume`.

    Returns
    -------
    ndarray
        sqrt(D(A, B, C, D) / 36); NaN where the determinant is negative.
    """
    u, v, w, U, V, W = _float_arrays(u, v, w, U, V, W)
    # Vertices A, B, C, D ↔ p1, p2, p3, p4.
    D = cm_tetrahedron(W * W, V * V, u * u, U * U, v * v, w * w)
    with np.errstate(invalid="ignore"):
        return np.sqrt(np.where(D >= 0, D, np.nan)) / 6
