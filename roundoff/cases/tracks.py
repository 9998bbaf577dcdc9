"""Trajectory families for tracking: anchors, a motion model, range noise, their files.

A trajectory family (``cases/tracks/*.toml``) names an anchor layout, a motion
(``cv``: constant velocity driven by white acceleration noise; ``turn``: the same with
the velocity turned by a fixed angle every step), the steps, the sampling interval, the
process noise intensity q and the range noise σ_r, and sweeps one of them. Each track
draws its start (position and velocity from the prior N(x₀, P₀) the filters start
with), its process noise and, every step, the ranges to every anchor: the true
distances plus N(0, σ_r²), clipped at 0 and rounded to the data dtype.

Everything is drawn through :mod:`roundoff.core.portable` (the same bits on every
machine). The turn is an exact rotation by the rational half-angle tangent t:
cos = (1 − t²)/(1 + t²), sin = 2t/(1 + t²), each rounded once (t = half the
angle, so the turn is 2·atan(angle/2) a step).
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from fractions import Fraction
from importlib.resources.abc import Traversable
from typing import Any

import numpy as np
import numpy.typing as npt

from roundoff.cases.files import FamilyError, default_cases_dir
from roundoff.cases.model import NAME_PATTERN
from roundoff.core import portable
from roundoff.core.dtypes import float_dtype

FloatArray = npt.NDArray[np.float64]

#: Most tracks one family may ask for per sweep value, and most steps per track.
MAX_TRACKS = 10_000
MAX_STEPS = 100_000
#: The parameters a family may sweep.
SWEEPABLE = ("noise", "q", "thin", "distance")
#: The anchor layouts and the motions.
LAYOUTS = ("ceiling", "room", "line", "far")
MOTIONS = ("cv", "turn")
#: The room's size (metres): anchors and tags live in [0, 10] × [0, 8] × [0, 3].
ROOM = (10.0, 8.0, 3.0)


@dataclass(frozen=True)
class TrackBatch:
    """Tracks of one (family, sweep value).

    stations (N, n, 3) float64 (rounded to the data dtype); ranges (N, T, n) in the
    data dtype, the measurements of steps 1..T; states (N, T + 1, 6) float64, the true
    position and velocity at steps 0..T; x0 (N, 6) the filters' initial estimate and
    p0 (6,) its prior variances (diagonal P₀); dt (s), q (m²/s³), sigma (m); ids (N,);
    turn (rad/s) the rate the true velocity turns at (0: constant velocity).
    """

    family: str
    parameter: str
    value: float
    stations: FloatArray
    ranges: npt.NDArray[np.floating[Any]]
    states: FloatArray
    x0: FloatArray
    p0: FloatArray
    dt: float
    q: float
    sigma: float
    ids: npt.NDArray[np.int64]
    turn: float = 0.0

    def true_model(self) -> tuple[FloatArray, FloatArray]:
        """F and Q of the motion that made the states (the PCRB's, whatever a filter
        assumes): F = [[I, dt I], [0, R]], R :func:`_motion`'s turn (I for constant
        velocity), Q the white-acceleration model's.

        Returns
        -------
        F, Q : ndarray, shape (6, 6)
        """
        c, s = _rotation(self.turn * self.dt) if self.turn else (1.0, 0.0)
        e, d = np.eye(3), self.dt
        F = np.block([[e, d * e], [0 * e, np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])]])
        Q = self.q * np.block([[d * d * d / 3 * e, d * d / 2 * e], [d * d / 2 * e, d * e]])
        return F, Q


@dataclass(frozen=True)
class TrackFamily:
    """A trajectory family as its file describes it."""

    name: str
    description: str
    layout: str
    motion: str
    anchors: int
    steps: int
    dt: float
    q: float
    noise: float
    turn: float
    thin: float
    distance: float
    prior: tuple[float, float]
    parameter: str
    values: tuple[float, ...]
    instances: int
    seed: int
    #: The ``user`` layout (:func:`user_track_family`): its anchors (n, 3), the box its
    #: tracks start in (xmin, xmax, ymin, ymax, zmin, zmax) and their speed (m/s).
    positions: tuple[tuple[float, float, float], ...] = ()
    region: tuple[float, ...] = ()
    speed: float = 1.0

    def generate(
        self, dtype: Any, index: int = 0, count: int | None = None, steps: int | None = None
    ) -> TrackBatch:
        """The tracks of the index-th sweep value.

        Parameters
        ----------
        dtype : float32 or float64
            The data dtype stations and ranges are rounded to.
        index : int
            Into :attr:`values`.
        count : int, optional
            Tracks (default :attr:`instances`); the first ``count`` of more are the same.
        steps : int, optional
            Steps (default :attr:`steps`).

        Returns
        -------
        TrackBatch
        """
        dt_ = float_dtype(dtype, argument="dtype")
        count = self.instances if count is None else count
        steps = self.steps if steps is None else steps
        value = self.values[index]
        sp, sv = self.prior
        p0 = np.array([sp * sp] * 3 + [sv * sv] * 3)
        par = {"noise": self.noise, "q": self.q, "thin": self.thin, "distance": self.distance}
        if self.parameter in par:
            par[self.parameter] = value
        stations = _anchors(self, par["thin"], count)
        n = stations.shape[1]
        # One generator per track: the first tracks of a larger run are the same tracks.
        firsts, starts, eps, noise = [], [], [], []
        for t in range(count):
            rng = np.random.default_rng([self.seed, index, t])
            first = _start(self, rng, par["distance"], steps * self.dt)
            firsts.append(first)
            starts.append(first + np.sqrt(p0) * portable.normal(rng, 6))
            eps.append(portable.normal(rng, (steps, 2, 3)))
            noise.append(portable.normal(rng, (steps, n)))
        x0 = np.array(starts).reshape(count, 6)
        states = _motion(
            self.motion,
            np.array(firsts).reshape(count, 6),
            np.array(eps).reshape(count, steps, 2, 3),
            self.dt,
            par["q"],
            self.turn,
        )
        st = stations.astype(dt_).astype(np.float64)
        with np.errstate(over="ignore"):
            dist = portable.norm(states[:, 1:, None, :3] - st[:, None, :, :], axis=3)
            noisy = dist + par["noise"] * np.array(noise).reshape(dist.shape)
            ranges = np.maximum(noisy, 0.0).astype(dt_)
        ids = index * 1_000_000 + np.arange(count)
        return TrackBatch(
            self.name, self.parameter, value, st, ranges, states, x0, p0, self.dt,
            par["q"], par["noise"], ids, self.turn if self.motion == "turn" else 0.0,
        )  # fmt: skip


def _anchors(fam: TrackFamily, thin: float, count: int) -> FloatArray:
    """(count, n, 3) anchor positions: the same layout for every track of a family."""
    W, D, H = ROOM
    layout, n = fam.layout, fam.anchors
    if layout == "user":
        pts = [list(p) for p in fam.positions]
    elif layout == "line":
        # Along x, each off the line by at most thin (alternating sides), on the ceiling.
        xs = [1.0 + 8.0 * i / max(n - 1, 1) for i in range(n)]
        pts = [[x, 4.0 + thin * (1 if i % 2 else -1) * (i + 1) / n, H] for i, x in enumerate(xs)]
    elif layout == "room":
        corners = [[0.5, 0.5], [W - 0.5, 0.5], [W - 0.5, D - 0.5], [0.5, D - 0.5]]
        extra = [[W / 2, 0.5], [W / 2, D - 0.5], [0.5, D / 2], [W - 0.5, D / 2]]
        xy = (corners + extra)[:n]
        pts = [[x, y, 0.3 if i % 2 else H - 0.3] for i, (x, y) in enumerate(xy)]
    else:
        # On the ceiling: a triangle for n = 3, then the corners and the walls' middles.
        tri = [[1.0, 1.0], [W - 1.0, 2.0], [W / 2, D - 1.0]]
        more = [[1.0, D - 1.0], [W - 1.0, D - 1.0], [W / 2, 1.0], [1.0, D / 2], [W - 1, D / 2]]
        pts = [[x, y, H] for x, y in (tri + more)[:n]]
    return np.broadcast_to(np.array(pts, dtype=np.float64), (count, n, 3)).copy()


def _start(
    fam: TrackFamily, rng: np.random.Generator, distance: float, duration: float
) -> FloatArray:
    """One track's true start (6,): a position in the room (far: shifted away along x;
    user: in its region) and a horizontal velocity of 1 m/s (ceiling: rising through the
    anchors' plane; user: of its speed)."""
    W, D, H = ROOM
    layout = fam.layout
    lo, hi = ([2.0, 2.0, 0.5], [W - 2.0, D - 2.0, 2.0])
    if layout == "user":
        lo, hi = list(fam.region[0::2]), list(fam.region[1::2])
    pos = portable.uniform(rng, lo, hi, 3)
    s, c = portable.sin_cos(2.0 * math.pi * portable.uniform(rng, 0.0, 1.0, 1))
    vel = np.array([c[0], s[0], 0.0])
    if layout == "user":
        vel = fam.speed * vel
    if layout == "ceiling":
        # Up through the anchors' plane and on above it: z from H − 1 to H + 1.
        pos[2] = H - 1.0
        vel[2] = 2.0 / duration
    if layout == "far":
        pos = pos + np.array([distance * W, 0.0, 0.0])
    return np.concatenate([pos, vel])


def _rotation(angle: float) -> tuple[float, float]:
    """cos and sin of a turn by 2·atan(angle/2) ≈ angle radians: the rational
    half-angle tangent t = angle/2 gives an exactly orthogonal pair, each rounded once
    (no libm: the same bits everywhere)."""
    t = Fraction(angle / 2.0)
    return float((1 - t * t) / (1 + t * t)), float(2 * t / (1 + t * t))


def _motion(
    motion: str, first: FloatArray, eps: FloatArray, dt: float, q: float, turn: float
) -> FloatArray:
    """(count, steps + 1, 6) true states: x_{k+1} = F x_k + w_k (and the velocity turned
    by ``turn`` radians a second for ``turn``), w_k ~ N(0, Q) of the white-acceleration
    model from the standard normals ``eps`` (count, steps, 2, 3) through the 2 × 2
    Cholesky factor of Q per axis."""
    count, steps = eps.shape[:2]
    # Products, not **: a float power goes through the C library's pow.
    l11 = math.sqrt(q * (dt * dt * dt) / 3.0)
    l21 = q * (dt * dt) / 2.0 / l11 if l11 else 0.0
    l22 = math.sqrt(max(q * dt - l21 * l21, 0.0))
    c, s = _rotation(turn * dt) if motion == "turn" else (1.0, 0.0)
    out = np.empty((count, steps + 1, 6))
    out[:, 0] = first
    x = first.copy()
    for k in range(steps):
        p, v = x[:, :3], x[:, 3:]
        vt = v.copy()
        vt[:, 0], vt[:, 1] = c * v[:, 0] - s * v[:, 1], s * v[:, 0] + c * v[:, 1]
        p_new = p + dt * v + l11 * eps[:, k, 0]
        v_new = vt + (l21 * eps[:, k, 0] + l22 * eps[:, k, 1])
        x = np.concatenate([p_new, v_new], axis=1)
        out[:, k + 1] = x
    return out


def _int_in(data: dict[str, Any], key: str, lo: int, hi: int, source: str, default: Any) -> int:
    v = data.get(key, default)
    if not isinstance(v, int) or isinstance(v, bool) or not lo <= v <= hi:
        raise FamilyError(f"{source}: {key} must be an int in {lo}..{hi}, got {v!r}")
    return v


def _nonneg(data: dict[str, Any], key: str, source: str, default: float) -> float:
    v = data.get(key, default)
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0 <= v < math.inf:
        raise FamilyError(f"{source}: {key} must be a finite number ≥ 0, got {v!r}")
    return float(v)


def _positive(data: dict[str, Any], key: str, source: str, default: float) -> float:
    v = _nonneg(data, key, source, default)
    if v == 0:
        raise FamilyError(f"{source}: {key} must be > 0")
    return v


def parse_track_family(data: dict[str, Any], source: str = "<dict>") -> TrackFamily:
    """A trajectory family from a parsed TOML table.

    Parameters
    ----------
    data : dict
        Keys name, description, layout, motion, anchors, steps, dt (s), q (m²/s³),
        noise (σ_r, m), turn (rad/s), thin (m), distance (room widths),
        prior_position (m) and prior_velocity (m/s), the standard deviations of the
        filters' prior (default 0.5 and 0.2), instances, seed, [sweep] (parameter one
        of :data:`SWEEPABLE`, values).
    source : str
        Where it came from (for error messages).

    Returns
    -------
    TrackFamily
        FamilyError naming the file and the key for any mistake.
    """
    known = {"name", "description", "layout", "motion", "anchors", "steps", "dt", "q"}
    known |= {"noise", "turn", "thin", "distance", "instances", "seed", "sweep"}
    known |= {"prior_position", "prior_velocity"}
    if unknown := set(data) - known:
        raise FamilyError(f"{source}: unknown keys {sorted(unknown)}")
    name = data.get("name")
    if not isinstance(name, str) or not NAME_PATTERN.match(name):
        raise FamilyError(f"{source}: name must be a file-name-safe identifier, got {name!r}")
    layout, motion = data.get("layout"), data.get("motion", "cv")
    if layout not in LAYOUTS:
        raise FamilyError(f"{source}: layout {layout!r} unknown; known: {list(LAYOUTS)}")
    if motion not in MOTIONS:
        raise FamilyError(f"{source}: motion {motion!r} unknown; known: {list(MOTIONS)}")
    dt = _nonneg(data, "dt", source, 0.1)
    if dt == 0:
        raise FamilyError(f"{source}: dt must be > 0")
    sweep = data.get(
        "sweep", {"parameter": "noise", "values": [_nonneg(data, "noise", source, 0.1)]}
    )
    if not isinstance(sweep, dict) or sweep.get("parameter") not in SWEEPABLE:
        raise FamilyError(f"{source}: sweep.parameter must be one of {list(SWEEPABLE)}")
    values = sweep.get("values")
    if not isinstance(values, list) or not values or len(values) > 64:
        raise FamilyError(f"{source}: sweep.values must be a list of 1..64 numbers")
    vals = tuple(_nonneg({"v": v}, "v", f"{source}: sweep.values", 0.0) for v in values)
    return TrackFamily(
        name,
        str(data.get("description", "")),
        str(layout),
        str(motion),
        _int_in(data, "anchors", 3, 8, source, 3),
        _int_in(data, "steps", 1, MAX_STEPS, source, 1000),
        dt,
        _nonneg(data, "q", source, 0.01),
        _nonneg(data, "noise", source, 0.1),
        _nonneg(data, "turn", source, 0.0),
        _nonneg(data, "thin", source, 0.0),
        _nonneg(data, "distance", source, 0.0),
        (
            _positive(data, "prior_position", source, 0.5),
            _positive(data, "prior_velocity", source, 0.2),
        ),
        str(sweep["parameter"]),
        vals,
        _int_in(data, "instances", 1, MAX_TRACKS, source, 100),
        _int_in(data, "seed", 0, 2**63 - 1, source, None),
    )


def user_track_family(
    stations: npt.ArrayLike,
    region: npt.ArrayLike,
    *,
    motion: str = "cv",
    steps: int = 200,
    dt: float = 0.1,
    q: float = 0.01,
    sigma: float = 0.05,
    turn: float = 0.0,
    speed: float = 1.0,
    prior: tuple[float, float] = (0.5, 0.2),
    tracks: int = 20,
    seed: int = 0,
) -> TrackFamily:
    """A trajectory family on a user's anchors: tracks starting in ``region`` at
    ``speed`` (m/s, horizontal, a random heading), the motion model and the noise given.

    Parameters
    ----------
    stations : array-like, shape (n, 3)
        The anchors (3 ≤ n ≤ 8, finite), in metres.
    region : array-like, shape (6,)
        xmin, xmax, ymin, ymax, zmin, zmax of the start positions.
    motion : str
        "cv" or "turn" (at ``turn`` rad/s).
    steps, dt, q, sigma : int, float, float, float
        Steps a track, the interval (s), the process noise intensity (m²/s³) and the
        range noise σ_r (m).
    turn, speed : float
    prior : (float, float)
        Standard deviations of the filters' prior position (m) and velocity (m/s).
    tracks, seed : int

    Returns
    -------
    TrackFamily
        Named ``your_tracks``; ValueError naming the argument for any mistake.
    """
    st = np.asarray(stations, dtype=np.float64)
    box = np.asarray(region, dtype=np.float64)
    if st.ndim != 2 or st.shape[1] != 3 or not 3 <= st.shape[0] <= 8:
        raise ValueError(f"stations: need (n, 3) with 3 ≤ n ≤ 8, got shape {st.shape}")
    if box.shape != (6,) or not (box[0::2] <= box[1::2]).all():
        raise ValueError(f"region: need xmin ≤ xmax, ymin ≤ ymax, zmin ≤ zmax, got {box}")
    if not (np.isfinite(st).all() and np.isfinite(box).all()):
        raise ValueError("stations and region must be finite")
    if motion not in MOTIONS:
        raise ValueError(f"motion: {motion!r} unknown; known: {list(MOTIONS)}")
    for name, v in (("dt", dt), ("sigma", sigma), ("speed", speed), ("prior", min(prior))):
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"{name}: must be a finite number > 0, got {v}")
    for name, v in (("q", q), ("turn", turn)):
        if not (math.isfinite(v) and v >= 0):
            raise ValueError(f"{name}: must be a finite number ≥ 0, got {v}")
    if not (1 <= tracks <= MAX_TRACKS and 1 <= steps <= MAX_STEPS):
        raise ValueError(f"tracks, steps: need 1..{MAX_TRACKS} and 1..{MAX_STEPS}")
    positions = tuple((float(a), float(b), float(c)) for a, b, c in st)
    return TrackFamily(
        "your_tracks", "your anchors and motion model", "user", motion, len(positions),
        steps, dt, q, sigma, turn, 0.0, 0.0, (float(prior[0]), float(prior[1])), "noise",
        (sigma,), tracks, seed, positions, tuple(float(v) for v in box), speed,
    )  # fmt: skip


def track_families_dir() -> Traversable:
    """Where the shipped trajectory family files are: ``cases/tracks``.

    Returns
    -------
    Traversable
    """
    return default_cases_dir().joinpath("tracks")


def load_track_families(directory: Traversable | None = None) -> dict[str, TrackFamily]:
    """Every ``*.toml`` trajectory family of a folder, by name.

    Parameters
    ----------
    directory : Traversable, optional
        Default :func:`track_families_dir`.

    Returns
    -------
    dict of str to TrackFamily
        Sorted by file name.
    """
    folder = track_families_dir() if directory is None else directory
    out: dict[str, TrackFamily] = {}
    for entry in sorted(folder.iterdir(), key=lambda e: e.name):
        if not entry.name.endswith(".toml"):
            continue
        try:
            fam = parse_track_family(tomllib.loads(entry.read_text()), entry.name)
        except tomllib.TOMLDecodeError as exc:
            raise FamilyError(f"{entry.name}: not valid TOML ({exc})") from exc
        if fam.name in out:
            raise FamilyError(f"{entry.name}: name {fam.name!r} is used by another family")
        out[fam.name] = fam
    return out
