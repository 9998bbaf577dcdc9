"""Random draws that are the same bits on every machine: uniforms, normals, rotations,
directions (only ``Generator.random`` and ``Generator.integers`` are used)."""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from roundoff.core.portable.elementary import log

FloatArray = npt.NDArray[np.float64]


def uniform(
    rng: np.random.Generator, low: Any = 0.0, high: Any = 1.0, size: Any = None
) -> FloatArray:
    """Uniform draws in [low, high): low + (high - low) · U, U from ``rng.random``.

    ``Generator.random`` is an exact multiple of 2⁻⁵³, and the affine map is evaluated
    here by numpy (never contracted into a fused multiply-add), so the draws are the
    same bits on every machine.

    Parameters
    ----------
    rng : numpy.random.Generator
    low, high : float or array-like
    size : int or tuple of int, optional

    Returns
    -------
    ndarray of float64
    """
    lo = np.asarray(low, dtype=np.float64)
    hi = np.asarray(high, dtype=np.float64)
    shape = np.broadcast_shapes(lo.shape, hi.shape) if size is None else size
    return lo + (hi - lo) * rng.random(shape)


def normal(rng: np.random.Generator, size: int | tuple[int, ...]) -> FloatArray:
    """Standard normal draws (Marsaglia's polar method over :func:`uniform` and :func:`log`).

    Parameters
    ----------
    rng : numpy.random.Generator
    size : int or tuple of int

    Returns
    -------
    ndarray of float64
    """
    shape = (size,) if isinstance(size, int) else tuple(size)
    want = int(np.prod(shape, dtype=np.int64))
    out = np.empty(0)
    while out.size < want:
        pairs = (want - out.size + 1) // 2
        m = pairs + pairs // 4 + 8  # 1 - π/4 of the pairs are rejected
        u = uniform(rng, -1.0, 1.0, m)
        v = uniform(rng, -1.0, 1.0, m)
        s = u * u + v * v
        keep = (s > 0) & (s < 1)
        u, v, s = u[keep], v[keep], s[keep]
        f = np.sqrt(-2.0 * log(s) / s)
        out = np.concatenate([out, np.stack([u * f, v * f], axis=1).ravel()])
    return out[:want].reshape(shape)


#: Quaternion components are drawn from [-QUATERNION_RANGE, QUATERNION_RANGE]: their
#: squares' sums stay below 2^42, so every numerator below is an exact integer.
QUATERNION_RANGE = 2**20


def rotations(rng: np.random.Generator, count: int) -> FloatArray:
    """Uniformly random rotations, each entry a ratio of integers rounded once.

    A quaternion q = (a, b, c, d) of integers, uniform in the ball of radius 2^20
    (rejection from the cube), gives the rotation whose entries are integer
    polynomials of degree 2 over n = a² + b² + c² + d²: an exactly orthogonal
    rational matrix of determinant +1, uniform over SO(3) up to the lattice.
    Each entry is computed exactly in integers and rounded once by the division.

    Parameters
    ----------
    rng : numpy.random.Generator
    count : int

    Returns
    -------
    ndarray, shape (count, 3, 3)
    """
    K = QUATERNION_RANGE
    got = np.empty((0, 4), dtype=np.int64)
    while got.shape[0] < count:
        q = rng.integers(-K, K + 1, size=(2 * (count - got.shape[0]) + 8, 4), dtype=np.int64)
        n = (q * q).sum(axis=1)  # integers: exact in any order
        got = np.concatenate([got, q[(n > 0) & (n <= K * K)]])
    a, b, c, d = (got[:count, i] for i in range(4))
    n = a * a + b * b + c * c + d * d
    num = np.empty((count, 3, 3), dtype=np.int64)
    num[:, 0, 0] = a * a + b * b - c * c - d * d
    num[:, 0, 1] = 2 * (b * c - a * d)
    num[:, 0, 2] = 2 * (b * d + a * c)
    num[:, 1, 0] = 2 * (b * c + a * d)
    num[:, 1, 1] = a * a - b * b + c * c - d * d
    num[:, 1, 2] = 2 * (c * d - a * b)
    num[:, 2, 0] = 2 * (b * d - a * c)
    num[:, 2, 1] = 2 * (c * d + a * b)
    num[:, 2, 2] = a * a - b * b - c * c + d * d
    return num.astype(np.float64) / n.astype(np.float64)[:, None, None]


def unit_vectors(rng: np.random.Generator, count: int) -> FloatArray:
    """Uniformly random unit vectors: the third column of :func:`rotations` (each entry
    a ratio of integers rounded once, the vector exactly of length 1 before rounding).

    Parameters
    ----------
    rng : numpy.random.Generator
    count : int

    Returns
    -------
    ndarray, shape (count, 3)
    """
    return rotations(rng, count)[:, :, 2].copy()
