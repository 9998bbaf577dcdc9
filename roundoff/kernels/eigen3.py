"""The smallest eigenvalue of symmetric 3×3 matrices by cyclic Jacobi, compiled.

The same operations, in the same order, as the numpy form
(:func:`roundoff.multi.lowest.lowest_eigenvalue`), one matrix at a time: every
operation is an IEEE one (no fused multiply-add: ``fastmath`` is off), so the two give
the same bits and the iteration's answers do not depend on which one ran.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from roundoff.kernels.jit import half_eps, kernel, like, np_minimum


@kernel
def _lowest(H: Any, sweeps: int, out: Any) -> None:
    u = half_eps(H[0, 0, 0])
    limit = like(u, 1.0) / np.sqrt(u)
    half = like(u, 0.5)
    one = like(u, 1.0)
    two = like(u, 2.0)
    zero = like(u, 0.0)
    for c in range(H.shape[0]):
        # m00, m01, m02, m11, m12, m22
        m = np.empty(6, dtype=H.dtype)
        m[0] = H[c, 0, 0] * half + H[c, 0, 0] * half
        m[1] = H[c, 0, 1] * half + H[c, 1, 0] * half
        m[2] = H[c, 0, 2] * half + H[c, 2, 0] * half
        m[3] = H[c, 1, 1] * half + H[c, 1, 1] * half
        m[4] = H[c, 1, 2] * half + H[c, 2, 1] * half
        m[5] = H[c, 2, 2] * half + H[c, 2, 2] * half
        finite = True
        for i in range(3):
            for j in range(3):
                finite &= np.isfinite(H[c, i, j])
        for _ in range(sweeps):
            rotated = False
            for k in range(3):
                # pairs (0,1), (0,2), (1,2); the third index r; entries (p,r), (q,r)
                if k == 0:
                    ipq, ipp, iqq, ipr, iqr = 1, 0, 3, 2, 4
                elif k == 1:
                    ipq, ipp, iqq, ipr, iqr = 2, 0, 5, 1, 4
                else:
                    ipq, ipp, iqq, ipr, iqr = 4, 3, 5, 1, 2
                apq, app, aqq = m[ipq], m[ipp], m[iqq]
                act = (apq != zero) and not (abs(apq) <= u * np.sqrt(abs(app * aqq)))
                act = act and np.isfinite(apq)
                if not act:
                    continue
                rotated = True
                theta = (aqq - app) / (two * apq)
                sign = one if theta >= zero else -one
                if abs(theta) <= limit:
                    t = sign / (abs(theta) + np.sqrt(one + theta * theta))
                else:
                    t = half / (theta if theta != zero else one)
                if not np.isfinite(t):
                    t = zero
                cs = one / np.sqrt(one + t * t)
                sn = t * cs
                apr, aqr = m[ipr], m[iqr]
                m[ipp] = app - t * apq
                m[iqq] = aqq + t * apq
                m[ipq] = zero
                m[ipr] = cs * apr - sn * aqr
                m[iqr] = sn * apr + cs * aqr
            if not rotated:
                break
        low = np_minimum(np_minimum(m[0], m[3]), m[5])
        out[c] = low if finite else like(u, np.nan)


def lowest_eigenvalue(H: Any, sweeps: int) -> Any:
    """λ_min of (N, 3, 3) symmetric float32 or float64 matrices (NaN where not finite).

    Parameters
    ----------
    H : ndarray, shape (N, 3, 3)
    sweeps : int
        Jacobi sweeps at most.

    Returns
    -------
    ndarray, shape (N,), in H's dtype
    """
    out = np.empty(H.shape[0], dtype=H.dtype)
    if H.shape[0]:
        _lowest(np.ascontiguousarray(H), sweeps, out)
    return out
