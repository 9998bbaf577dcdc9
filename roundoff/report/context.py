"""What every section builder reads: the results, the families, the costs, the culprits."""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator, Mapping, Sequence
from concurrent.futures import Executor, Future
from contextlib import contextmanager
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from roundoff.analysis import recommend
from roundoff.analysis.table import Cols, distinct, first_seen, groups, quantile
from roundoff.localize import culprits as where
from roundoff.report import drawn
from roundoff.report.blocks import Figure, Section

#: The report's commands, for the "Reproduce" lines.
REPORT_COMMAND = "roundoff report"


@dataclass
class Context:
    """Inputs of a report build.

    cols: the results table's columns (:func:`roundoff.results.columns`);
    families: the :class:`roundoff.cases.Family` objects by name (regime, roles,
    description, sweep); command: how the report was made; ops: operations per
    solve by method and dtype (deterministic); timings: ns per solve measured on
    this machine (information only: shown in the Cost section, never decisive);
    found: fuzzing results (method, precision, recorded and replayed bits, case,
    file); meta: version, commit, seeds, counts for the header; figures: draw them;
    multi: the multi-station sweep's columns (more than three stations), or None.
    """

    cols: Cols
    families: Mapping[str, Any]
    command: str = REPORT_COMMAND
    ops: Mapping[str, Mapping[str, float]] = field(default_factory=dict)
    timings: Mapping[str, Mapping[str, float]] | None = None
    found: Sequence[Mapping[str, Any]] = ()
    meta: Mapping[str, str] = field(default_factory=dict)
    figures: bool = True
    #: The multi-station table's columns (roundoff.analysis.multi.as_columns), if run.
    multi: Cols | None = None
    #: The processes that draw figures while the sections build (:func:`drawing`), or None.
    pool: Executor | None = field(default=None, repr=False)
    #: The family figures by (family, kind), asked for before the sections build
    #: (:func:`roundoff.report.sections.families.draw_figures`), or None.
    family_figures: dict[tuple[str, str], Figure | None] | None = field(default=None, repr=False)
    #: Each placeholder :meth:`draw` returned (by id), the figure being drawn for it.
    pending: dict[int, tuple[Figure, Future[Figure | None]]] = field(
        default_factory=dict, repr=False
    )
    #: The figure files to draw (None: all of them), where one block is asked for.
    only_figures: frozenset[str] | None = None
    #: The command that prints one block again given its id (None: not from a stored run).
    reproduce: str | None = None
    #: Run the range truth's lower bound on its sample (roundoff.report.bounds).
    bounds: bool = True
    #: Where drawn figures are kept and looked up (:mod:`roundoff.report.drawn`), or None.
    store: Path | None = None
    #: The keys of the figures this build asked for (what a whole build keeps in ``store``).
    drawn_keys: set[str] = field(default_factory=set, repr=False)

    def wants(self, name: str) -> bool:
        """Whether the figure file ``name`` is to be drawn (figures on, and asked for).

        Parameters
        ----------
        name : str
            Its file name, e.g. ``cost_accuracy.png``.

        Returns
        -------
        bool
        """
        return self.figures and (self.only_figures is None or name in self.only_figures)

    def draw(self, fn: Callable[..., Figure | None], *args: Any) -> Figure | None:
        """``fn(*args)``, a figure: on :attr:`pool` if there is one (a placeholder now,
        replaced by the drawn figure when the report is built, :func:`resolve`), else here.

        Parameters
        ----------
        fn : callable
            A module-level function (sent to another process with its arguments).
        *args
            Its arguments: only the columns and rows it reads (they are copied over).

        Returns
        -------
        Figure or None
        """
        entry = None if self.store is None else drawn.key(fn, args)
        if self.store is not None and entry is not None:
            self.drawn_keys.add(entry)
            found, fig = drawn.load(self.store, entry)
            if found:
                return fig
        if self.pool is None:
            return _drawn(fn, *args, store=self.store, entry=entry)
        placeholder = Figure("", "", b"")
        job = self.pool.submit(_drawn, fn, *args, store=self.store, entry=entry)
        self.pending[id(placeholder)] = (placeholder, job)
        return placeholder

    def compute(self, fn: Callable[..., Any], *args: Any) -> Callable[[], Any]:
        """``fn(*args)`` on :attr:`pool` if there is one (started now, beside the
        figures), else here; the result when the returned function is called.

        Parameters
        ----------
        fn : callable
            A module-level function (sent to another process with its arguments).
        *args
            Its arguments.

        Returns
        -------
        callable
            No arguments; returns ``fn(*args)``.
        """
        if self.pool is None:
            value = fn(*args)
            return lambda: value
        return self.pool.submit(fn, *args).result

    @cached_property
    def family_names(self) -> list[str]:
        return [str(f) for f in first_seen(self.cols["family"])]

    def regime(self, family: str) -> str:
        """The regime a family belongs to (its file's ``regime``, else its name).

        Parameters
        ----------
        family : str

        Returns
        -------
        str
        """
        fam = self.families.get(family)
        regime = getattr(fam, "regime", None) if fam is not None else None
        return str(regime) if regime else family

    def with_role(self, role: str) -> list[str]:
        """The measured families whose file gives them a role.

        Parameters
        ----------
        role : str
            One of :data:`roundoff.cases.ROLES`.

        Returns
        -------
        list of str
        """
        return [
            f
            for f in self.family_names
            if f in self.families and role in getattr(self.families[f], "roles", ())
        ]

    @cached_property
    def advice(self) -> list[recommend.Advice]:
        return recommend.advise(self.cols, self.ops, {f: self.regime(f) for f in self.family_names})

    @cached_property
    def culprits(self) -> list[where.Culprit]:
        return where.culprits(self.cols) if where.localized(self.cols) else []

    def group_rows(self, keys: Sequence[str], sel: Any = None) -> list[tuple[tuple[Any, ...], Any]]:
        """Row indices per distinct key tuple (:func:`roundoff.analysis.table.groups`).

        Parameters
        ----------
        keys : sequence of str
        sel : ndarray of bool, optional

        Returns
        -------
        list of (tuple, ndarray of intp)
        """
        return groups(self.cols, keys, sel)

    @cached_property
    def family_index(self) -> dict[str, Any]:
        """Row indices of every family, computed once."""
        return {str(f): idx for (f,), idx in groups(self.cols, ["family"])}

    def family_rows(self, family: str) -> Any:
        """The rows of one family (ascending).

        Parameters
        ----------
        family : str

        Returns
        -------
        ndarray of intp
        """
        return self.family_index.get(family, np.zeros(0, dtype=np.intp))

    @cached_property
    def index(self) -> dict[tuple[str, str, str], Any]:
        """Row indices of every (family, precision, method), computed once."""
        return {
            (str(f), str(p), str(m)): idx
            for (f, p, m), idx in groups(self.cols, ["family", "precision", "method"])
        }

    def rows(self, family: str, precision: str, method: str) -> Any:
        """The rows of one group.

        Parameters
        ----------
        family, precision, method : str
            The group.

        Returns
        -------
        ndarray of intp
        """
        return self.index.get((family, precision, method), np.zeros(0, dtype=np.intp))

    def p99_bits(self, family: str, precision: str, method: str) -> float:
        """p99 bits lost of one group (total losses included).

        Parameters
        ----------
        family, precision, method : str
            The group.

        Returns
        -------
        float
            NaN for an empty group.
        """
        idx = self.rows(family, precision, method)
        return quantile(self.cols["bits_lost"][idx], 0.99) if idx.size else float("nan")

    def p99_rho(self, family: str, precision: str, method: str) -> float:
        """p99 ρ over the cases away from a status boundary (lost ones count as inf).

        Parameters
        ----------
        family, precision, method : str
            The group.

        Returns
        -------
        float
        """
        c = self.cols
        idx = self.rows(family, precision, method)
        idx = idx[(c["truth_status"][idx] == 0) & ~c["in_band"][idx]]
        return quantile(c["rho"][idx], 0.99) if idx.size else float("nan")

    def lost_share(self, family: str, precision: str, method: str) -> float:
        """Share of the cases with a real exact solution that got no answer.

        Parameters
        ----------
        family, precision, method : str
            The group.

        Returns
        -------
        float
        """
        return self.lost_shares(family, precision, method)[0]

    def lost_shares(self, family: str, precision: str, method: str) -> tuple[float, float]:
        """:meth:`lost_share`, and the share of those cases lost within the band.

        Parameters
        ----------
        family, precision, method : str
            The group.

        Returns
        -------
        tuple of float
            (lost, lost within the band), both fractions of the cases with a real
            exact solution.
        """
        c = self.cols
        idx = self.rows(family, precision, method)
        idx = idx[c["truth_status"][idx] == 0]
        if not idx.size:
            return float("nan"), float("nan")
        lost = c["lost"][idx]
        return float(lost.mean()), float((lost & c["in_band"][idx]).mean())


def total_cases(cols: Cols) -> int:
    """Distinct (family, data dtype, case id) in the table.

    Parameters
    ----------
    cols : dict of str to ndarray

    Returns
    -------
    int
    """
    fam_values, fam = distinct(cols["family"])
    dt_values, dt = distinct(cols["dtype"])
    case = np.asarray(cols["case_id"], dtype=np.int64)
    if case.size == 0:
        return 0
    low, span = int(case.min()), int(case.max()) - int(case.min()) + 1
    if fam_values.size * dt_values.size * span >= 1 << 62:  # one integer key would overflow
        return len(set(zip(fam.tolist(), dt.tolist(), case.tolist(), strict=True)))
    key = (fam * dt_values.size + dt) * span + (case - low)
    return int(np.unique(key).size)


def pct(x: float) -> str:
    """A share as a percentage with one decimal.

    Parameters
    ----------
    x : float

    Returns
    -------
    str
        "—" for NaN.
    """
    return "—" if not np.isfinite(x) else f"{100 * x:.1f}%"


def _drawn(
    fn: Callable[..., Figure | None],
    *args: Any,
    store: Path | None = None,
    entry: str | None = None,
) -> Figure | None:
    """``fn(*args)`` (in a worker, or here), under the report's floating-point state: log
    axes over values up to 2^53 and inf (no answer) overflow inside matplotlib's
    transforms by design (a worker of the report's pool started before :func:`build` set
    that state); filed in ``store`` under ``entry`` when both are given."""
    with np.errstate(all="ignore"):
        fig = fn(*args)
    if store is not None and entry is not None:
        drawn.save(store, entry, fig)
    return fig


@contextmanager
def drawing(ctx: Context, pool: Executor | None = None) -> Iterator[None]:
    """Draw the figures :meth:`Context.draw` is given on all cores while the sections
    build (drawing is most of a report's building time, and a figure depends on nothing
    but its arguments); none when figures are off, for one or two figures, or on one
    core.

    Parameters
    ----------
    ctx : Context
    pool : concurrent.futures.Executor, optional
        Workers to draw on (left running: the report's own, whose sweeps ran on them);
        default a process pool of all cores for the figures alone.

    Returns
    -------
    context manager
        :attr:`Context.pool` is set inside it.
    """
    import os
    from concurrent.futures import ProcessPoolExecutor

    workers = os.cpu_count() or 1
    # A figure or two (one asked for by id) draw sooner here than the processes start.
    few = ctx.only_figures is not None and len(ctx.only_figures) <= 2
    if not ctx.figures or (pool is None and workers <= 1) or few:
        yield
        return
    with contextlib.ExitStack() as own:
        ctx.pool = pool or own.enter_context(ProcessPoolExecutor(max_workers=workers))
        try:
            yield
        finally:
            ctx.pool = None
            for _, fut in ctx.pending.values():
                fut.cancel()


def resolve(ctx: Context, sections: list[Section]) -> list[Section]:
    """The sections with each placeholder figure replaced by the figure drawn for it
    (dropped where there was nothing to draw).

    Parameters
    ----------
    ctx : Context
    sections : list of Section

    Returns
    -------
    list of Section
    """
    for sec in sections:
        blocks = []
        for b in sec.blocks:
            hit = ctx.pending.get(id(b)) if isinstance(b, Figure) else None
            if hit is None or hit[0] is not b:
                blocks.append(b)
            else:
                drawn = hit[1].result()
                if drawn is not None:
                    blocks.append(drawn)
        sec.blocks = blocks
    ctx.pending.clear()
    return sections
