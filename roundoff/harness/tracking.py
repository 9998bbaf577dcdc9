"""The tracking sweep: every family × sweep value × precision × coupling × form, judged
both ways, one stored row per block (resumable), and the table of them.

A block runs one filter over the family's tracks (:func:`roundoff.tracking.track`),
judges it statistically on all of them (NEES in band, RMSE over the PCRB) and
numerically on the first ``truth_tracks`` against the exact recursion of its own inputs
(:func:`roundoff.truth.tracking.replay`, 200 bits checked against 400). With ``peers``,
FilterPy's filters run on the inputs of the conventional form's blocks
(:mod:`roundoff.tracking.peers`). Each finished block is a JSON file under
``out/blocks``, named by its key and the code's fingerprint: a rerun skips it, a change
of the measuring code measures it again.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Sequence
from concurrent.futures import Executor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa

from roundoff.cases.tracks import TrackFamily
from roundoff.harness.fingerprint import NOT_MEASURING, code_fingerprint
from roundoff.harness.store import write_json
from roundoff.tracking import COUPLINGS, FAILED, NOT_PD, judge, track
from roundoff.tracking.forms import FORMS
from roundoff.tracking.unscented import UKF_FORMS
from roundoff.truth.tracking import TRUTH_BITS, replay

#: Precisions: the data dtype and the filter's arithmetic.
TRACK_PRECISIONS = {
    "float32": ("float32", "float32"),
    "float64": ("float64", "float64"),
    "mixed": ("float32", "float64"),
}


@dataclass(frozen=True)
class Block:
    """One measurement: a family's sweep value, a precision, a coupling and a form."""

    family: TrackFamily
    index: int
    precision: str
    coupling: str
    form: str
    tracks: int
    steps: int
    truth_tracks: int

    @property
    def key(self) -> str:
        """The block's file name stem."""
        return (
            f"{self.family.name}-{self.index}-{self.precision}-{self.coupling}-{self.form}"
            f"-{self.tracks}x{self.steps}-t{self.truth_tracks}"
        )


def plan_tracking(
    families: Sequence[TrackFamily],
    couplings: Sequence[str],
    forms: Sequence[str] | None,
    precisions: Sequence[str],
    tracks: int | None,
    steps: int | None,
    truth_tracks: int,
    values: str = "all",
) -> list[Block]:
    """The blocks of a tracking sweep (the UKF only in its own forms).

    Parameters
    ----------
    families : sequence of TrackFamily
    couplings : sequence of str
        Built-in couplings, and user filters (names or ``package.module:function``:
        form "own", the float32 and float64 precisions, judged statistically).
    forms : sequence of str, optional
        Default every form (each coupling's own).
    precisions : sequence of str
        Keys of :data:`TRACK_PRECISIONS`.
    tracks, steps : int, optional
        Default the family's.
    truth_tracks : int
        Tracks judged against the exact recursion.
    values : str
        "all" sweep values, or "first".

    Returns
    -------
    list of Block
    """
    out = []
    for fam in families:
        for i in range(len(fam.values) if values == "all" else 1):
            for precision in precisions:
                for coupling in couplings:
                    if coupling not in COUPLINGS:
                        # A user's filter: its own form, in the data dtype it is given
                        # (it picks its own arithmetic, so "mixed" is not its to run).
                        if precision != "mixed":
                            n, t = tracks or fam.instances, steps or fam.steps
                            out.append(Block(fam, i, precision, coupling, "own", n, t, 0))
                        continue
                    own = UKF_FORMS if coupling == "ukf" else FORMS
                    for form in [f for f in (forms or own) if f in own]:
                        n, t = tracks or fam.instances, steps or fam.steps
                        out.append(
                            Block(fam, i, precision, coupling, form, n, t, min(truth_tracks, n))
                        )
    return out


def measure_block(block: Block, peers: bool = False) -> list[dict[str, Any]]:
    """The rows of one block (and of FilterPy's peers on its inputs, if asked and the
    form is the conventional one).

    Parameters
    ----------
    block : Block
    peers : bool

    Returns
    -------
    list of dict
        One row per filter: the block's keys and its measurements (module docstring).
    """
    data, compute = TRACK_PRECISIONS[block.precision]
    b = block.family.generate(data, block.index, count=block.tracks, steps=block.steps)
    user = block.coupling not in COUPLINGS
    t0 = time.perf_counter()
    res = track(
        b.stations, b.ranges, b.x0, b.p0, dt=b.dt, q=b.q, sigma=b.sigma,
        coupling=block.coupling, form=None if user else block.form, dtype=data,
        compute_dtype=None if user else compute,
    )  # fmt: skip
    seconds = time.perf_counter() - t0
    rows = [_row(block, res, b, seconds, block.coupling, block.form)]
    if peers and block.form == "conventional" and block.coupling != "loose_debiased":
        from roundoff.tracking.peers import PEERS, run_peer

        for name, coupling in PEERS.items():
            if coupling == block.coupling:
                t0 = time.perf_counter()
                peer = run_peer(name, res.inputs)
                rows.append(_row(block, peer, b, time.perf_counter() - t0, name, "filterpy"))
    return rows


def _row(
    block: Block, res: Any, b: Any, seconds: float, coupling: str, form: str
) -> dict[str, Any]:
    idx = list(range(block.truth_tracks))
    if res.inputs.coupling in COUPLINGS:
        # A peer's result carries the inputs of its own formulation (tracking.peers).
        num = judge.numerical(res, replay(res.inputs, tracks=idx, prec=TRUTH_BITS), idx)
    else:
        num = judge.unreplayed(res)  # a user's filter: no exact recursion known
    loose = res.inputs.coupling in ("loose", "loose_debiased")  # the first three anchors
    stations = b.stations[:, :3] if loose else b.stations
    stat = judge.statistical(res, b.states, stations, b.sigma, b.true_model())
    failed = ((res.flags & FAILED) > 0).any(axis=1)
    with np.errstate(all="ignore"):
        ratio = float(stat.rmse[-1] / stat.pcrb[-1])
    return {
        "family": block.family.name,
        "parameter": b.parameter,
        "value": float(b.value),
        "precision": block.precision,
        "arithmetic": res.compute_dtype,
        "coupling": coupling,
        "form": form,
        "tracks": block.tracks,
        "steps": block.steps,
        "state_eu_end": float(np.max(num.state_eu[:, -1])),
        "cov_eu_end": float(np.max(num.cov_eu[:, -1])),
        "state_eu_max": _max(num.state_eu),
        "cov_eu_max": _max(num.cov_eu),
        "truth_missing": int(num.truth_missing.sum()),
        "not_pd_steps": int(((res.flags & NOT_PD) > 0).sum()),
        "failed_tracks": int(failed.sum()),
        "nees_in_band": stat.consistent_share,
        "rmse_over_pcrb": ratio,
        "steps_per_second": block.tracks * block.steps / seconds if seconds > 0 else float("nan"),
    }


def _max(a: Any) -> float:
    """The largest judged error (inf where a track failed; NaN if none was judged)."""
    judged = a[~np.isnan(a)]
    return float(judged.max()) if judged.size else float("nan")


def tracking_fingerprint() -> str:
    """The hash of every measuring module, the tracking ones included.

    Returns
    -------
    str
        16 hex digits.
    """
    # The loose filters' R and bias come from the propagation formulas, which the
    # trilateration sweep does not measure with (so its NOT_MEASURING lists them).
    return code_fingerprint(set(NOT_MEASURING) - {"metrics/propagation.py"})


def run_tracking(
    blocks: Sequence[Block],
    out: Path,
    *,
    peers: bool = False,
    executor: Executor | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> pa.Table:
    """Measure every block not yet stored under ``out/blocks`` (by this code), and the
    table of all of them.

    Parameters
    ----------
    blocks : sequence of Block
    out : Path
        The run's folder.
    peers : bool
        FilterPy's filters beside the conventional blocks.
    executor : concurrent.futures.Executor, optional
        Workers (default: this process).
    progress : callable, optional
        ``progress(done, total)`` after each block.

    Returns
    -------
    pyarrow.Table
        One row per filter and block, in the blocks' order.
    """
    folder = out / "blocks"
    folder.mkdir(parents=True, exist_ok=True)
    stamp = tracking_fingerprint()

    def path(b: Block) -> Path:
        return folder / f"{b.key}{'-peers' if peers else ''}-{stamp}.json"

    todo = [b for b in blocks if not path(b).is_file()]
    done = len(blocks) - len(todo)
    if progress:
        progress(done, len(blocks))
    if executor is None:
        results: Any = ((b, measure_block(b, peers)) for b in todo)
    else:
        futures = [(b, executor.submit(measure_block, b, peers)) for b in todo]
        results = ((b, f.result()) for b, f in futures)
    for b, rows in results:
        # Each block on disk as soon as it is measured: an interrupted run keeps it.
        write_json(path(b), {"rows": rows})
        done += 1
        if progress:
            progress(done, len(blocks))
    rows = [r for b in blocks for r in json.loads(path(b).read_text())["rows"]]
    return pa.Table.from_pylist(rows)
