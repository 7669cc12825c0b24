"""``teleopsim tune``: choose parameters that minimise an objective over a seeded batch.

The objective is an arithmetic expression over the metric columns of a sweep table, e.g.
``slave.late_rms + 1e-6 * slave.chattering``, evaluated on every run of a batch and aggregated
(mean by default). The batch is one run of the scenario, or the runs of a sweep file's axes
(e.g. the mass and payload draws of ``paper-montecarlo-v1``) around it; every candidate is
evaluated on the *same* draws (common random numbers), so the objective is a deterministic
function of the parameters and differences between candidates are not sampling noise.

The optimiser is :func:`scipy.optimize.differential_evolution`: it needs no gradient (metrics
of a sliding-mode controller are not smooth in its gains, and settling times jump), respects
box bounds, is seeded and so repeatable, and evaluates a whole population per generation, which
is handed to the sweep executors in one go (``vectorized=True``), so a generation runs in
parallel on the process pool or a Dask cluster. SciPy is already a core dependency; Optuna's
samplers would add a dependency for no gain on a handful of bounded parameters. A run that
fails (diverged, invalid) or whose objective is not finite scores ``penalty``.

Every arm whose parameters move must appear in the objective (a search that sees only the slave
is free to wreck the master). The scenario's own values are scored on the same batch first, the
baseline; the best candidate is reported next to it, with a warning when it sits on a bound of
the search box, and ``best.toml`` records the batch and the :func:`score` command that
reproduces its objective.
"""

from __future__ import annotations

import ast
import csv
import dataclasses
import functools
import json
import math
import shlex
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO, cast

import numpy as np

from teleopsim._errors import ParameterError
from teleopsim.sweeps._worker import RunTask, derived_metric_names, run_chunk
from teleopsim.sweeps.executors import Executor, WorkerLost, make_executor
from teleopsim.sweeps.spec import BASE_KEY, SweepSpec, _check_axis, _get_path, load_sweep

__all__ = ["Objective", "Score", "TuneParam", "TuneResult", "parse_params", "score", "tune"]

_FUNCS: dict[str, Callable[..., float]] = {
    "abs": abs,
    "sqrt": math.sqrt,
    "log": math.log,
    "log10": math.log10,
    "exp": math.exp,
    "min": min,
    "max": max,
}
_AGGREGATES = ("mean", "median", "max")
_ARMS = ("master", "slave")
_PENALTY = 1e3
#: A best value within this fraction of its searched range from a bound is "on the bound".
_BOUND_TOL = 0.01


def metric_columns() -> list[str]:
    """Every metric an objective may use (the metric columns of a sweep table)."""
    from teleopsim.sim._metrics import metric_names

    return [*metric_names(), *derived_metric_names()]


class Objective:
    """A safe arithmetic expression over metric names.

    Numbers, ``+ - * / **``, unary minus, parentheses, the functions ``abs, sqrt, log, log10,
    exp, min, max`` and metric names written as they are (``slave.late_rms``).

    Parameters
    ----------
    text : str
        The expression.
    known : sequence of str, optional
        Allowed names (default: :func:`metric_columns`).

    Raises
    ------
    ParameterError
        Naming ``--objective`` for a syntax error, an unsupported construct or an unknown name.

    Examples
    --------
    >>> f = Objective("slave.late_rms + 1e-3 * slave.chattering")
    >>> f.names
    ['slave.late_rms', 'slave.chattering']
    >>> f({"slave.late_rms": 0.5, "slave.chattering": 100.0})
    0.6
    """

    def __init__(self, text: str, known: Sequence[str] | None = None) -> None:
        self.text = text
        known = list(known) if known is not None else metric_columns()
        self.names: list[str] = []
        try:
            tree = ast.parse(text, mode="eval")
            self._check(tree.body, known)
        except SyntaxError as err:
            raise ParameterError(
                "--objective", f"must be an expression ({err.msg})", text
            ) from None
        except (RecursionError, MemoryError):
            raise ParameterError(
                "--objective", "must not nest operators or parentheses this deeply", text
            ) from None
        self._tree = tree.body

    def _dotted(self, node: ast.expr) -> str | None:
        if isinstance(node, ast.Name):
            return node.id
        if isinstance(node, ast.Attribute):
            head = self._dotted(node.value)
            return None if head is None else f"{head}.{node.attr}"
        return None

    def _check(self, node: ast.expr, known: Sequence[str]) -> None:
        if isinstance(node, ast.Constant):
            if isinstance(node.value, bool) or not isinstance(node.value, (int, float)):
                raise ParameterError("--objective", "may hold numbers only", self.text)
        elif isinstance(node, (ast.Name, ast.Attribute)):
            name = self._dotted(node)
            if name is None or name not in known:
                raise ParameterError(
                    "--objective",
                    f"names {name!r}, not a metric; metrics are e.g. slave.late_rms, "
                    "slave.chattering, slave.settling_time, payload.peak_error "
                    "(docs/sweeps.md lists them)",
                    self.text,
                )
            if name not in self.names:
                self.names.append(name)
        elif isinstance(node, ast.BinOp) and isinstance(
            node.op, (ast.Add, ast.Sub, ast.Mult, ast.Div, ast.Pow)
        ):
            self._check(node.left, known)
            self._check(node.right, known)
        elif isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
            self._check(node.operand, known)
        elif (
            isinstance(node, ast.Call)
            and isinstance(node.func, ast.Name)
            and node.func.id in _FUNCS
            and not node.keywords
        ):
            for a in node.args:
                self._check(a, known)
        else:
            raise ParameterError(
                "--objective",
                "may use numbers, metric names, + - * / **, and abs, sqrt, log, log10, exp, "
                f"min, max (not {type(node).__name__})",
                self.text,
            )

    def _eval(self, node: ast.expr, m: Mapping[str, float]) -> float:
        if isinstance(node, ast.Constant):
            return float(cast(float, node.value))  # numbers only (see _check)
        if isinstance(node, (ast.Name, ast.Attribute)):
            v = m.get(self._dotted(node) or "")
            return math.nan if v is None else float(v)
        if isinstance(node, ast.BinOp):
            a, b = self._eval(node.left, m), self._eval(node.right, m)
            op = node.op
            if isinstance(op, ast.Add):
                return a + b
            if isinstance(op, ast.Sub):
                return a - b
            if isinstance(op, ast.Mult):
                return a * b
            if isinstance(op, ast.Div):
                return a / b if b != 0 else math.nan
            return float(a**b) if a >= 0 else math.nan
        if isinstance(node, ast.UnaryOp):
            v = self._eval(node.operand, m)
            return -v if isinstance(node.op, ast.USub) else v
        assert isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
        args = [self._eval(a, m) for a in node.args]
        try:
            return float(_FUNCS[node.func.id](*args))
        except (ValueError, TypeError, OverflowError):
            return math.nan

    def __call__(self, metrics: Mapping[str, float]) -> float:
        """The expression's value for one run's metrics (NaN if undefined)."""
        try:
            return self._eval(self._tree, metrics)
        except OverflowError:
            return math.nan


@dataclass(frozen=True)
class TuneParam:
    """A tuned parameter: the scenario keys it sets, its bounds and its scale.

    Attributes
    ----------
    name : str
        As given (``K``, or a full key such as ``slave.controller.K``).
    keys : tuple of str
        Dotted scenario keys set to the value (``K`` on both arms sets two).
    low, high : float
        Bounds.
    log : bool
        Search ``log10`` of the value (for gains spanning decades; needs ``low > 0``).
    """

    name: str
    keys: tuple[str, ...]
    low: float
    high: float
    log: bool = False

    @property
    def bounds(self) -> tuple[float, float]:
        """Bounds in the searched coordinate."""
        if self.log:
            return math.log10(self.low), math.log10(self.high)
        return self.low, self.high

    def value(self, u: float) -> float:
        """Parameter value of the searched coordinate ``u``."""
        return float(10.0**u) if self.log else float(u)

    def coord(self, v: float) -> float:
        """Searched coordinate of the value ``v`` (clipped to the bounds)."""
        v = min(max(v, self.low), self.high)
        return math.log10(v) if self.log else v


def _parse_bound(where: str, name: str, text: str) -> tuple[float, float, bool]:
    parts = text.split(":")
    if len(parts) not in (2, 3) or (len(parts) == 3 and parts[2] != "log"):
        raise ParameterError(where, f"must give {name}=LOW:HIGH or {name}=LOW:HIGH:log", text)
    try:
        lo, hi = float(parts[0]), float(parts[1])
    except ValueError:
        raise ParameterError(where, f"must give numbers for {name}=LOW:HIGH", text) from None
    log = len(parts) == 3
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise ParameterError(where, f"must have finite LOW < HIGH for {name}", text)
    if log and lo <= 0:
        raise ParameterError(where, f"must have LOW > 0 for a log scale of {name}", text)
    return lo, hi, log


def parse_params(
    params: str | Sequence[str],
    bounds: str | Sequence[str] | None,
    scenario: Mapping[str, Any],
    arm: str = "both",
) -> list[TuneParam]:
    """Parse ``--params`` and ``--bounds``.

    Parameters
    ----------
    params : str or sequence of str
        ``"K,gamma_0"`` or ``"K=0.5:20:log,gamma_0=1:100"`` (bounds inline). A name without a
        dot is a controller gain of ``arm``; a dotted name is a scenario key.
    bounds : str or sequence of str, optional
        ``"K=0.5:20:log,gamma_0=1:100"`` for names given without bounds.
    scenario : mapping
        The scenario as a dict (:meth:`Scenario.to_dict`), to check the keys.
    arm : {"both", "master", "slave"}
        Whose controller a short name means; ``"both"`` sets the same value on both arms.

    Raises
    ------
    ParameterError
        Naming ``--params``, ``--bounds`` or ``--arm``.
    """
    if arm not in ("both", "master", "slave"):
        raise ParameterError("--arm", "must be 'both', 'master' or 'slave'", arm)
    items = [s.strip() for s in (params.split(",") if isinstance(params, str) else params)]
    items = [s for s in items if s]
    if not items:
        raise ParameterError("--params", "must name at least one parameter", params)
    given: dict[str, str] = {}
    if bounds:
        for b in bounds.split(",") if isinstance(bounds, str) else bounds:
            name, sep, rng = b.strip().partition("=")
            if not sep:
                raise ParameterError("--bounds", "must look like NAME=LOW:HIGH[:log]", b)
            given[name.strip()] = rng.strip()
    arms = ("master", "slave") if arm == "both" else (arm,)
    out: list[TuneParam] = []
    seen: set[str] = set()
    for item in items:
        name, sep, rng = item.partition("=")
        name = name.strip()
        if name in seen:
            raise ParameterError("--params", "must not repeat a parameter", name)
        seen.add(name)
        if not sep:
            if name not in given:
                raise ParameterError(
                    "--bounds", f"must give bounds for {name} (NAME=LOW:HIGH)", bounds
                )
            rng = given[name]
        lo, hi, log = _parse_bound("--params" if sep else "--bounds", name, rng)
        keys = (name,) if "." in name else tuple(f"{a}.controller.{name}" for a in arms)
        for key in keys:
            try:
                v = _get_path(scenario, key)
            except KeyError:
                raise ParameterError(
                    "--params", f"must name parameters of the scenario ({key} is not one)", name
                ) from None
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise ParameterError(
                    "--params", f"must name numeric parameters ({key} = {v!r})", name
                )
        out.append(TuneParam(name, keys, lo, hi, log))
    unused = [k for k in given if k not in seen]
    if unused:
        raise ParameterError("--bounds", "names a parameter not in --params", unused[0])
    return out


@dataclass(frozen=True)
class Score:
    """A candidate's objective on the whole batch.

    Attributes
    ----------
    objective : float
        The aggregate of the per-run values (``penalty`` for a run that failed).
    failed_runs : int
        Runs that failed or whose objective was not finite.
    runs : int
        Runs in the batch.
    terms : dict of str to float
        Batch mean of every metric the objective names (NaN if no run gave a finite value).
    """

    objective: float
    failed_runs: int
    runs: int
    terms: dict[str, float]


@dataclass
class TuneResult:
    """Outcome of :func:`tune`.

    Attributes
    ----------
    best : dict of str to float
        The best parameter values found, by name.
    objective : float
        Their objective.
    baseline : float
        The objective of the scenario's own values, on the same batch.
    best_terms, baseline_terms : dict of str to float
        Batch means of the objective's metrics for the best values and for the baseline.
    warnings : list of str
        One per parameter whose best value sits on a bound of the search (within 1 % of the
        searched range): the optimum may lie outside.
    rescore : str
        The command that re-scores ``best.toml`` on the same batch (also written into it).
    evaluations : int
        Candidates evaluated (each on the whole batch).
    runs : int
        Simulations run.
    history : list of dict
        One row per candidate (see ``history.csv``).
    message : str
        The optimiser's termination message.
    out : Path
        Where ``best.toml``, ``history.csv`` and ``tune.json`` were written.
    elapsed : float
        Wall time (s).
    """

    best: dict[str, float]
    objective: float
    baseline: float
    best_terms: dict[str, float]
    baseline_terms: dict[str, float]
    warnings: list[str]
    rescore: str
    evaluations: int
    runs: int
    history: list[dict[str, Any]]
    message: str
    out: Path
    elapsed: float


@dataclass(frozen=True)
class _Batch:
    """The runs every candidate is scored on."""

    base: dict[str, Any]  # the scenario with the sweep's overrides, as a dict
    runs: list[dict[str, Any]]  # each run's overrides
    window: float  # payload window (s)
    sweep: SweepSpec | None
    draws: int  # draws per cell of the sweep (1 without one)

    def describe(self) -> str:
        """One line saying what the batch is."""
        if self.sweep is None:
            return "one run of this scenario"
        return (
            f"sweep {_sweep_ref(self.sweep)} (seed {self.sweep.seed}), {self.draws} draw(s) of "
            f"its axes other than base, with its overrides: {len(self.runs)} run(s)"
        )


def _sweep_ref(spec: SweepSpec) -> str:
    """How a command line names the sweep: its file (absolute) or its built-in id."""
    ref = spec.source or spec.id
    return str(Path(ref).resolve()) if Path(ref).is_file() else ref


def _batch(scenario: Any, sweep: SweepSpec | None, runs: int | None, keys: set[str]) -> _Batch:
    """The batch around ``scenario``; ``keys`` (the tuned ones) must not be set by the sweep."""
    if sweep is None:
        if runs not in (None, 1):
            raise ParameterError("--runs", "needs --sweep (the draws to repeat)", runs)
        return _Batch(scenario.to_dict(), [{}], 2.0, None, 1)
    if runs is not None and (isinstance(runs, bool) or not isinstance(runs, int) or runs < 1):
        raise ParameterError("--runs", "must be an integer >= 1", runs)
    clash = sorted(keys & set(sweep.overrides))
    if clash:  # the re-score applies the overrides to best.toml: they would win there
        where = f"must not be set by the overrides of {sweep.id}"
        raise ParameterError("--params", where, clash[0])
    try:
        base = scenario.replace(**sweep.overrides).to_dict()
    except ParameterError as err:
        raise ParameterError(
            "--sweep", f"overrides must fit the scenario ({err.field}: {err.requirement})", sweep.id
        ) from None
    axes = tuple(a for a in sweep.axes if a.key != BASE_KEY)
    draws = runs if runs is not None else sweep.runs
    spec = dataclasses.replace(
        sweep, axes=axes, bases={"scenario": base}, base="scenario", runs=draws
    )
    for a in axes:
        if a.key in keys:
            raise ParameterError("--params", f"must not be an axis of the sweep ({a.where})", a.key)
        _check_axis(spec, a)
    return _Batch(base, [r.overrides for r in spec.all_runs()], sweep.payload_window, sweep, draws)


def _check_settings(aggregate: str, penalty: float) -> None:
    if aggregate not in _AGGREGATES:
        raise ParameterError("--aggregate", "must be one of " + ", ".join(_AGGREGATES), aggregate)
    if isinstance(penalty, bool) or not (
        isinstance(penalty, (int, float)) and math.isfinite(penalty)
    ):
        raise ParameterError("--penalty", "must be a finite number", penalty)


def _arms_moved(key: str) -> tuple[str, ...]:
    """The arms a scenario key moves: its own, or both for a key outside the arms."""
    head = key.split(".", 1)[0]
    return (head,) if head in _ARMS else _ARMS


def _check_covers_arms(obj: Objective, params: Sequence[TuneParam]) -> None:
    """Refuse an objective blind to an arm whose parameters move."""
    for arm in _ARMS:
        moved = [k for p in params for k in p.keys if arm in _arms_moved(k)]
        if moved and not any(n.startswith(f"{arm}.") for n in obj.names):
            raise ParameterError(
                "--objective",
                f"must score every arm whose parameters move: {moved[0]} moves the {arm}, so "
                f"add a {arm} metric (e.g. {arm}.late_rms) or tune one arm only (--arm)",
                obj.text,
            )


def _evaluate(
    ex: Executor,
    batch: _Batch,
    candidates: Sequence[Mapping[str, float]],
    obj: Objective,
    aggregate: str,
    penalty: float,
) -> list[Score]:
    """Score each candidate (scenario keys to values) on every run of the batch, in one go."""
    from teleopsim.sweeps.runner import DEFAULT_CHUNK

    n = len(batch.runs)
    tasks = [
        RunTask(c * n + r, batch.base, {**ov, **cand}, batch.window)
        for c, cand in enumerate(candidates)
        for r, ov in enumerate(batch.runs)
    ]
    size = max(DEFAULT_CHUNK, 2 * ex.threads_per_task)
    fn = functools.partial(run_chunk, threads=ex.threads_per_task)
    chunks = [tasks[i : i + size] for i in range(0, len(tasks), size)]
    recs: dict[int, dict[str, Any]] = {}
    for chunk, result in ex.map_unordered(fn, chunks):
        if isinstance(result, (WorkerLost, BaseException)):
            for t in chunk:
                recs[t.index] = {"status": "error", "message": str(result)}
        else:
            for rec, _ in result:
                recs[int(rec["run"])] = rec
    scores = []
    for c in range(len(candidates)):
        per_run, failed = [], 0
        terms: dict[str, list[float]] = {name: [] for name in obj.names}
        for r in range(n):
            rec = recs[c * n + r]
            m = rec.get("metrics") or {}
            v = obj(m) if rec.get("status") == "ok" else math.nan
            if not math.isfinite(v):
                failed += 1
                v = float(penalty)
            per_run.append(v)
            for name in obj.names:
                terms[name].append(float(m.get(name, math.nan)))
        arr = np.asarray(per_run)
        agg = float(
            np.mean(arr)
            if aggregate == "mean"
            else np.median(arr)
            if aggregate == "median"
            else np.max(arr)
        )
        means = {
            name: float(np.nanmean(t)) if np.any(np.isfinite(t)) else math.nan
            for name, t in ((name, np.asarray(v)) for name, v in terms.items())
        }
        scores.append(Score(agg, failed, n, means))
    return scores


def _rescore_command(
    path: Path, obj: Objective, batch: _Batch, aggregate: str, penalty: float
) -> str:
    """The ``teleopsim tune --score`` command that re-scores ``path`` on ``batch``."""
    args = ["teleopsim", "tune", str(path), "--score", "--objective", _one_line(obj.text)]
    if batch.sweep is not None:
        args += ["--sweep", _sweep_ref(batch.sweep), "--runs", str(batch.draws)]
    if aggregate != "mean":
        args += ["--aggregate", aggregate]
    if penalty != _PENALTY:
        args += ["--penalty", repr(float(penalty))]
    return shlex.join(args)


def _one_line(text: str) -> str:
    return " ".join(text.split())


def _bound_warnings(params: Sequence[TuneParam], best: Mapping[str, float]) -> list[str]:
    """A warning for each best value within ``_BOUND_TOL`` of the searched range of a bound.

    The baseline may lie outside the bounds and win: that counts as on (beyond) the bound.
    """
    out = []
    for p in params:
        lo, hi = p.bounds
        v = best[p.name]
        u = v if not p.log else math.log10(v) if v > 0 else -math.inf
        tol = _BOUND_TOL * (hi - lo)
        side = "lower" if u - lo <= tol else "upper" if hi - u <= tol else None
        if side is not None:
            out.append(
                f"{p.name} = {v:.6g} sits on or beyond the {side} bound of "
                f"[{p.low:g}, {p.high:g}]: the optimum may lie beyond it; widen --bounds"
            )
    return out


def score(
    scenario: Any,
    objective: Objective | str,
    *,
    sweep: SweepSpec | str | Path | None = None,
    runs: int | None = None,
    aggregate: str = "mean",
    penalty: float = _PENALTY,
    workers: int | None = None,
    scheduler: str | None = None,
    executor: str | Executor = "auto",
) -> Score:
    """Score the scenario's own values on a batch, exactly as :func:`tune` scores a candidate.

    ``teleopsim tune SCENARIO --score`` calls this; the command written into ``best.toml``
    re-scores the tuned scenario on its tuning batch and gives its tuned objective.

    Parameters
    ----------
    scenario : Scenario
        The scenario to score.
    objective, sweep, runs, aggregate, penalty, workers, scheduler, executor
        As for :func:`tune`.

    Returns
    -------
    Score

    Raises
    ------
    ParameterError
        For invalid settings, before anything runs.
    """
    obj = objective if isinstance(objective, Objective) else Objective(objective)
    _check_settings(aggregate, penalty)
    spec = load_sweep(sweep) if isinstance(sweep, (str, Path)) else sweep
    batch = _batch(scenario, spec, runs, set())
    own = not isinstance(executor, Executor)
    ex = executor if isinstance(executor, Executor) else make_executor(workers, scheduler, executor)
    try:
        return _evaluate(ex, batch, [{}], obj, aggregate, penalty)[0]
    finally:
        if own:
            ex.close()


def tune(
    scenario: Any,
    params: list[TuneParam],
    objective: Objective | str,
    out: str | Path,
    *,
    sweep: SweepSpec | str | Path | None = None,
    runs: int | None = None,
    aggregate: str = "mean",
    penalty: float = _PENALTY,
    maxiter: int = 20,
    popsize: int = 8,
    tol: float = 0.01,
    seed: int = 0,
    workers: int | None = None,
    scheduler: str | None = None,
    executor: str | Executor = "auto",
    stream: TextIO | None = None,
) -> TuneResult:
    """Minimise ``objective`` over ``params`` with differential evolution.

    Parameters
    ----------
    scenario : Scenario
        The scenario to tune (its values are the baseline).
    params : list of TuneParam
        What to tune (:func:`parse_params`).
    objective : Objective or str
        Per-run expression over metrics, aggregated over the batch. It must name a metric of
        every arm whose parameters move (a key outside ``master.``/``slave.`` moves both).
    out : str or Path
        Output directory: ``best.toml`` (a full scenario, ``teleopsim run best.toml``; its
        header records the batch and the command that re-scores it), ``history.csv`` (every
        candidate) and ``tune.json`` (settings and outcome).
    sweep : SweepSpec, str or Path, optional
        A sweep whose axes (other than ``base``) define the batch around ``scenario``.
    runs : int, optional
        Draws per cell of the batch (default: the sweep's ``runs``).
    aggregate : {"mean", "median", "max"}
        How a candidate's per-run values combine.
    penalty : float
        Value of a run that failed or whose objective is not finite.
    maxiter, popsize, tol, seed
        Passed to :func:`scipy.optimize.differential_evolution` (population
        ``popsize * len(params)``, at least 5).
    workers, scheduler, executor
        As for :func:`~teleopsim.sweeps.run_sweep`.
    stream : text file, optional
        Progress lines (one per generation); ``None`` for none.

    Returns
    -------
    TuneResult

    Raises
    ------
    ParameterError
        For invalid settings, before anything runs.
    """
    from scipy.optimize import differential_evolution

    t0 = time.perf_counter()
    obj = objective if isinstance(objective, Objective) else Objective(objective)
    _check_settings(aggregate, penalty)
    for name, v, lo in (("--maxiter", maxiter, 0), ("--popsize", popsize, 1)):
        if isinstance(v, bool) or not isinstance(v, int) or v < lo:
            raise ParameterError(name, f"must be an integer >= {lo}", v)
    _check_covers_arms(obj, params)
    spec = load_sweep(sweep) if isinstance(sweep, (str, Path)) else sweep
    batch = _batch(scenario, spec, runs, {k for p in params for k in p.keys})
    # every bound must give a valid scenario (checked on the first batch run)
    from teleopsim.sim.scenario import apply_overrides, scenario_from_dict

    for p in params:
        for bound in (p.low, p.high):
            try:
                scenario_from_dict(
                    apply_overrides(batch.base, {**batch.runs[0], **dict.fromkeys(p.keys, bound)})
                )
            except ParameterError as err:
                raise ParameterError(
                    "--bounds",
                    f"must give valid scenarios ({err.field}: {err.requirement})",
                    f"{p.name}={bound:g}",
                ) from None
    outdir = Path(out)
    outdir.mkdir(parents=True, exist_ok=True)
    own = not isinstance(executor, Executor)
    ex = executor if isinstance(executor, Executor) else make_executor(workers, scheduler, executor)
    history: list[dict[str, Any]] = []
    tried: list[dict[str, float]] = []  # each history row's scenario values, by key
    state = {"generation": -1, "runs": 0}

    def evaluate(cands: list[dict[str, float]], kind: str) -> list[float]:
        """Objective of each candidate (scenario keys to values), on the whole batch."""
        scores = _evaluate(ex, batch, cands, obj, aggregate, penalty)
        state["runs"] += len(cands) * len(batch.runs)
        tried.extend(cands)
        for cand, sc in zip(cands, scores, strict=True):
            history.append(
                {
                    "evaluation": len(history),
                    "generation": state["generation"],
                    "kind": kind,
                    **{p.name: cand[p.keys[0]] for p in params},
                    "objective": sc.objective,
                    "failed_runs": sc.failed_runs,
                    "runs": sc.runs,
                    **{f"mean {n}": v for n, v in sc.terms.items()},
                }
            )
        return [sc.objective for sc in scores]

    def vectorized(x: np.ndarray) -> np.ndarray:
        state["generation"] += 1
        cols = np.atleast_2d(x.T if x.ndim == 2 else x[:, None].T)  # (S, D)
        cands = [
            {k: p.value(float(u)) for p, u in zip(params, row, strict=True) for k in p.keys}
            for row in cols
        ]
        scores = evaluate(cands, "search")
        best = min(history, key=lambda r: r["objective"])
        if stream is not None:
            shown = ", ".join(f"{p.name} = {best[p.name]:.4g}" for p in params)
            stream.write(
                f"  generation {state['generation']}: {len(cands)} candidates x "
                f"{len(batch.runs)} runs, best {best['objective']:.6g} ({shown}), "
                f"{time.perf_counter() - t0:.1f} s\n"
            )
            stream.flush()
        _write_history(outdir / "history.csv", history)
        return np.asarray(scores)

    # the baseline: the scenario's own value of every tuned key
    own_vals = {k: float(_get_path(batch.base, k)) for p in params for k in p.keys}
    result_msg = ""
    try:
        baseline = evaluate([own_vals], "baseline")[0]
        if stream is not None:
            stream.write(f"  baseline ({scenario.id}): objective {baseline:.6g}\n")
        res = differential_evolution(
            vectorized,
            [p.bounds for p in params],
            maxiter=maxiter,
            popsize=popsize,
            tol=tol,
            seed=seed,
            polish=False,
            vectorized=True,
            updating="deferred",
            x0=np.array([p.coord(own_vals[p.keys[0]]) for p in params]),
        )
        result_msg = str(res.message)
    except KeyboardInterrupt:
        result_msg = "interrupted"
        if not history:
            raise
    finally:
        if own:
            ex.close()
        if history:
            _write_history(outdir / "history.csv", history)
    base_row = history[0]
    best_row = min(history, key=lambda r: r["objective"])
    best = {p.name: float(best_row[p.name]) for p in params}
    terms = {n: (float(base_row[f"mean {n}"]), float(best_row[f"mean {n}"])) for n in obj.names}
    warnings = _bound_warnings(params, best)
    path = outdir / "best.toml"
    rescore = _rescore_command(path, obj, batch, aggregate, penalty)
    tuned = scenario.replace(
        **tried[best_row["evaluation"]],
        id=f"{scenario.id}-tuned",
        description=(
            f"{scenario.id} with {', '.join(f'{k} = {v:.6g}' for k, v in best.items())} "
            f"tuned for {aggregate} of {_one_line(obj.text)} (teleopsim tune)"
        ),
    )
    header = [
        f"Tuned by teleopsim tune from {scenario.id}: minimise the {aggregate} over "
        f"{len(batch.runs)} run(s) of",
        f"  {_one_line(obj.text)}",
        f"batch: {batch.describe()}",
        f"best {best_row['objective']:.6g} (baseline {base_row['objective']:.6g}: "
        f"{scenario.id}'s own values on the same batch); {len(history)} candidates, "
        "see history.csv",
        *(f"warning: {w}" for w in warnings),
        f"re-score: {rescore}",
    ]
    path.write_text("".join(f"# {line}\n" for line in header) + tuned.to_toml())
    summary = {
        "scenario": scenario.id,
        "params": [dataclasses.asdict(p) for p in params],
        "objective": obj.text,
        "aggregate": aggregate,
        "penalty": penalty,
        "batch_runs": len(batch.runs),
        "sweep": spec.id if spec is not None else None,
        "batch": {
            "sweep": _sweep_ref(spec) if spec is not None else None,
            "seed": spec.seed if spec is not None else None,
            "draws": batch.draws,
        },
        "optimizer": {
            "method": "scipy.optimize.differential_evolution",
            "maxiter": maxiter,
            "popsize": popsize,
            "tol": tol,
            "seed": seed,
            "polish": False,
            "message": result_msg,
        },
        "best": best,
        "best_objective": best_row["objective"],
        "baseline": {p.name: own_vals[p.keys[0]] for p in params},
        "baseline_objective": base_row["objective"],
        "terms": {n: {"baseline": b, "best": t} for n, (b, t) in terms.items()},
        "warnings": warnings,
        "rescore": rescore,
        "evaluations": len(history),
        "runs": state["runs"],
        "elapsed": time.perf_counter() - t0,
    }
    (outdir / "tune.json").write_text(json.dumps(summary, indent=1) + "\n")
    if result_msg == "interrupted":
        raise KeyboardInterrupt
    return TuneResult(
        best=best,
        objective=float(best_row["objective"]),
        baseline=float(base_row["objective"]),
        best_terms={n: t for n, (_, t) in terms.items()},
        baseline_terms={n: b for n, (b, _) in terms.items()},
        warnings=warnings,
        rescore=rescore,
        evaluations=len(history),
        runs=state["runs"],
        history=history,
        message=result_msg,
        out=outdir,
        elapsed=time.perf_counter() - t0,
    )


def _write_history(path: Path, rows: list[dict[str, Any]]) -> None:
    names: dict[str, None] = {}
    for r in rows:
        for k in r:
            names.setdefault(k, None)
    tmp = path.with_suffix(".csv.tmp")
    with tmp.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(list(names))
        for r in rows:
            w.writerow([repr(v) if isinstance(v, float) else v for v in (r.get(k) for k in names)])
    tmp.replace(path)
