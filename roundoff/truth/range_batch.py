"""The range truth of a batch: the float starts (the squared minimizers, their mirror and
lifted images, the caller's), their certification in integers, the flat-valley route, the
symmetric pairs and the side test — :func:`roundoff.truth.multistation.multilaterate`'s
"range" objective (its module docstring says what is certified)."""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from roundoff.core import portable
from roundoff.core.status import NO_ANSWER, Status
from roundoff.truth import intmat, range_ls, squared, valley
from roundoff.truth import side as side_test
from roundoff.truth.solver import rational_pairs


def _range_starts(
    stations: npt.NDArray[Any],
    cases: list[tuple[Any, ...]],
    prec: int,
    extra: npt.NDArray[np.float64] | None,
    weights: list[list[int] | None],
) -> tuple[list[Any], list[int], list[squared.Answer]]:
    """The float starts of the range truth (each case's squared minimizers, their mirror
    and lifted images, and the finite rows of ``extra``), their cases, and each case's
    squared answer (whose flags the range answer keeps)."""
    starts: list[Any] = []
    owners: list[int] = []
    sq = []
    planes = _planes(stations)
    for j, (A, R, k) in enumerate(cases):
        ans = squared.squared_case(A, R, prec, weights[j])
        sq.append(ans)
        if ans[0] & int(Status.DEGENERATE_STATIONS):
            continue  # collinear: a circle of minimizers, none to certify
        pts: list[Any] = []
        if ans[3] != 0:
            # Two starts where the squared truth has two minimizers (coplanar stations,
            # or Beck's hard case off a plane).
            two = 2 if ans[0] & int(Status.COPLANAR_STATIONS) or ans[1] != ans[2] else 1
            pts = list(
                rational_pairs(
                    np.array([ans[1], ans[2]][:two], dtype=object),
                    np.array([ans[3]] * two, dtype=object),
                    np.array([k] * two, dtype=object),
                )[0]
            )
        more = [q for p in pts for q in _float_mirror(stations[j], planes[j], p)]
        given = [] if extra is None else [p for p in extra[j] if np.isfinite(p).all()]
        starts.extend(pts + more + given)
        owners.extend([j] * (len(pts) + len(more) + len(given)))
    return starts, owners, sq


def _range_answers(
    stations: npt.NDArray[Any],
    ranges: npt.NDArray[Any],
    cases: list[tuple[Any, ...]],
    prec: int,
    extra: npt.NDArray[np.float64] | None = None,
    sigma: npt.NDArray[np.float64] | None = None,
    weights: list[list[int] | None] | None = None,
) -> list[tuple[squared.Answer, int]]:
    """Range least squares for a batch: float starts (the squared minimizers, their
    mirrors, and ``extra`` (M, k, 3) given by the caller), integer refinement, the best;
    with ``sigma`` (M, n), the side test; with integer ``weights`` per case (None: all
    1), the objective Σ Wᵢρᵢ² on every route (the flat valley's included)."""
    frac = prec + 32
    ws = weights or [None] * len(cases)
    starts, owners, sq = _range_starts(stations, cases, prec, extra, ws)
    fw = range_ls.float_weights(ws, ranges.shape[1])
    found = (
        range_ls.float_newton(
            stations[owners], ranges[owners], np.array(starts).reshape(-1, 3), fw[owners]
        )
        if starts
        else np.zeros((0, 3))
    )
    best: list[tuple[list[int], int] | None] = [None] * len(cases)
    certified: list[list[tuple[list[int], int]]] = [[] for _ in cases]
    seen: dict[int, list[Any]] = {}
    failed: dict[int, list[Any]] = {}
    for p, j in zip(found, owners, strict=True):
        A, R, k = cases[j]
        if not np.isfinite(p).all():
            continue
        # Starts that reached the same float point need one refinement, not several.
        size = float(np.ptp(stations[j], axis=0).max()) + float(np.abs(p).max())
        if any(np.abs(p - q).max() <= 1e-9 * size for q in seen.get(j, [])):
            continue
        seen.setdefault(j, []).append(p)
        X = [range_ls.to_fixed(float(c), k, frac) for c in p]
        got = range_ls.refine(X, A, R, frac, prec, ws[j])
        (failed.setdefault(j, []) if got is None else certified[j]).append(got or p)
        if got is not None and ((held := best[j]) is None or got[1] < held[1]):
            best[j] = got
    valley.certify(stations, ranges, cases, failed, best, prec, frac, ws)
    fl = [bool(a[0] & int(Status.COPLANAR_STATIONS)) for a in sq]
    mirrors, planes = side_test.mirror_minima(
        stations, ranges, cases, best, certified, sigma, fl, prec, frac, ws
    )
    out = []
    for j, (A, R, k) in enumerate(cases):
        flag = sq[j][0]
        found_j = best[j]
        if found_j is None:
            bad = flag if flag & int(NO_ANSWER) else int(Status.NOT_CONVERGED)
            out.append(((bad, [0, 0, 0], [0, 0, 0], 0), k))
            continue
        X = found_j[0]
        if flag & int(Status.COPLANAR_STATIONS):
            out.append(((int(Status.COPLANAR_STATIONS), *_mirror_pair(X, A, frac), 1 << frac), k))
        else:
            pair = _symmetric_pair(X, A, R, sq[j], frac, prec, ws[j])
            flag = 0
            if sigma is not None and (sigma[j] > 0).all():
                pair = pair or side_test.side_pair(
                    stations[j], ranges[j], cases[j], found_j, certified[j], sigma[j], prec, frac,
                    mirrors.get(j, []), planes.get(j), ws[j],
                )  # fmt: skip
                flag = int(Status.AMBIGUOUS_SIDE) if pair is not None else 0
            out.append(((flag, *(pair or (X, list(X))), 1 << frac), k))
    return out


def _mirror_pair(X: list[int], A: list[Any], frac: int) -> tuple[list[int], list[int]]:
    """Coplanar stations: X and its mirror image in their plane, (upper, lower)."""
    nu = intmat.plane_normal(A)
    Y = range_ls.mirror(X, A, nu, frac)
    side = sum((X[i] - (A[0][i] << frac)) * nu[i] for i in range(3))
    return (X, Y) if side >= 0 else (Y, X)


def _symmetric_pair(
    X: list[int],
    A: list[Any],
    R: list[int],
    sq: squared.Answer,
    frac: int,
    prec: int,
    W: list[int] | None = None,
) -> tuple[list[int], list[int]] | None:
    """Both range minimizers where the data are exactly mirror-symmetric (Beck's hard
    case off a plane: the squared truth's two minimizers U, L give the plane, their
    perpendicular bisector): (upper, lower), upper on U's side, the mirror image of the
    certified X certified in turn; None where the data are not exactly symmetric."""
    status, U, L, den = sq
    if status != 0 or den == 0 or U == L:
        return None
    d = [U[i] - L[i] for i in range(3)]
    m2 = [U[i] + L[i] for i in range(3)]  # 2·den·(midpoint)
    dd = d[0] ** 2 + d[1] ** 2 + d[2] ** 2

    def reflected(P: list[int], scale: int) -> list[int]:
        # P·2^-scale reflected, times den·dd·2^scale: exact integers.
        t = sum((2 * den * P[i] - (m2[i] << scale)) * d[i] for i in range(3))
        return [P[i] * den * dd - t * d[i] for i in range(3)]

    Wt = W or [1] * len(A)
    triples = zip(A, R, Wt, strict=True)
    stations = {(tuple(a[i] * den * dd for i in range(3)), r, w) for a, r, w in triples}
    # Symmetric data: each (station, range, weight) has its mirror image among them.
    if any(
        (tuple(reflected(a, 0)), r, w) not in stations for a, r, w in zip(A, R, Wt, strict=True)
    ):
        return None
    Y = [c // (den * dd) for c in reflected(X, frac)]
    certified = range_ls.refine(Y, A, R, frac, prec, W)
    if certified is None:
        return None
    Y = certified[0]
    side = sum((2 * den * X[i] - (m2[i] << frac)) * d[i] for i in range(3))
    return (X, Y) if side >= 0 else (Y, X)


def _planes(stations: npt.NDArray[Any]) -> list[tuple[Any, Any, Any]]:
    """Each case's centroid, singular values and least-squares plane normal, from one
    one-sided Jacobi over the batch (per case the same bits as one at a time: a case
    whose columns are orthogonal is rotated no further; one call per start was 43% of
    the range truth's time)."""
    st = np.asarray(stations, dtype=np.float64)
    if st.shape[0] == 0:
        return []
    cs = [st[j].mean(axis=0) for j in range(st.shape[0])]
    s, v = portable.singular_values(np.stack([st[j] - cs[j] for j in range(st.shape[0])]))
    return [(cs[j], s[j], v[j, :, 2]) for j in range(st.shape[0])]


def _float_mirror(stations: npt.NDArray[Any], plane: Any, p: npt.NDArray[np.float64]) -> list[Any]:
    """More starts: p reflected in the stations' least-squares plane (``plane``: its
    centroid, the singular values and the normal, :func:`_planes`), and, where the
    stations are nearly coplanar and p nearly on their plane, p lifted off it on both
    sides (on the plane of coplanar stations the out-of-plane gradient is zero, so
    Newton from there never finds minima off it)."""
    st = np.asarray(stations, dtype=np.float64)
    c, s, normal = plane
    size = float(portable.norm(st - c).max())
    along = float(portable.dot(p - c, normal))
    height = abs(along)
    out = [p - 2.0 * height * np.sign(along) * normal]
    if s[-1] <= 1e-3 * s[0] and height <= 0.05 * size:
        out += [p + 0.05 * size * normal, p - 0.05 * size * normal]
    return out
