"""``teleopsim sweep-report DIR``: the figures of a sweep and a short HTML page.

Written into ``DIR/report/`` (or another directory):

``distributions.png``
    Box plots (or violins) per group of settling time, late RMS error and chattering of both
    arms, the master-slave mismatch and the peak error after the payload step.
``heatmap.png``
    For a sweep with exactly two grid axes: the median of the slave's settling time, late RMS
    error, chattering and peak payload error in each cell, and the failure rate.
``failure_rate.png``
    Share of runs per cell that did not finish ``"ok"``.
``sensitivity.png``
    For random axes: the slave's metrics against each drawn parameter.
``index.html``
    The figures, a table of medians and 10-90 % ranges per group, and the failure messages.

Groups are the values of the base axis (e.g. the controller) if the sweep has one, else the
slave's controller kind. The data come from the sweep's journal, so a report can be drawn
while the sweep is still running or after it was interrupted.
"""

from __future__ import annotations

import html
import math
import re
from collections import Counter
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from teleopsim import plots
from teleopsim._errors import ParameterError
from teleopsim.sweeps.spec import BASE_KEY, _column_value
from teleopsim.sweeps.store import SweepStore, read_table

__all__ = ["DISTRIBUTION_METRICS", "write_report"]

#: ``(column, label)`` of the distribution panels: master row, then slave row.
DISTRIBUTION_METRICS: list[tuple[str, str]] = [
    ("master.settling_time", "master settling time (s)"),
    ("master.late_rms", "master late RMS error (rad)"),
    ("master.chattering", "master chattering (N m/s)"),
    ("mismatch.late_rms", "mismatch q_m - q_s, late RMS (rad)"),
    ("slave.settling_time", "slave settling time (s)"),
    ("slave.late_rms", "slave late RMS error (rad)"),
    ("slave.chattering", "slave chattering (N m/s)"),
    ("payload.peak_error", "peak error after payload (rad)"),
]
_LOG = (
    "master.late_rms",
    "slave.late_rms",
    "master.chattering",
    "slave.chattering",
    "mismatch.late_rms",
    "payload.peak_error",
)
_HEAT_METRICS = [
    ("slave.settling_time", "median slave settling time (s)"),
    ("slave.late_rms", "median slave late RMS error (rad)"),
    ("slave.chattering", "median slave chattering (N m/s)"),
    ("payload.peak_error", "median peak payload error (rad)"),
]
_NUMBER = re.compile(r"[-+]?\d+(\.\d*)?([eE][-+]?\d+)?")
_CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Roboto,sans-serif;max-width:1200px;
margin:2em auto;padding:0 1em;color:#222;line-height:1.45}
h1{font-size:1.5em}h2{border-bottom:1px solid #ccc;padding-bottom:.2em;margin-top:2em}
table{border-collapse:collapse;margin:1em 0;font-size:.85em}
th,td{border:1px solid #ccc;padding:.25em .5em;text-align:right}th{background:#f3f3f3}
td.l,th.l{text-align:left}figure{margin:1.5em 0}figure img{max-width:100%;border:1px solid #eee}
figcaption{font-size:.9em;color:#555}code{font-size:.9em}
"""


def _grid_axes(spec: dict[str, Any]) -> list[dict[str, Any]]:
    return [a for a in spec["axes"] if "values" in a]


def _axis_labels(axis: dict[str, Any]) -> list[str]:
    if "labels" in axis:
        return [str(s) for s in axis["labels"]]
    return [_short(_column_value(v)) for v in axis["values"]]


def _short(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def _cell_index(spec: dict[str, Any], cell: int) -> list[int]:
    grid = _grid_axes(spec)
    if not grid:
        return []
    if spec["combine"] == "zip":
        return [cell] * len(grid)
    shape = tuple(len(a["values"]) for a in grid)
    return [int(i) for i in np.unravel_index(cell, shape)]


def _group_column(spec: dict[str, Any]) -> str:
    for a in spec["axes"]:
        if a["key"] == BASE_KEY:
            return str(a["name"])
    return "slave.controller"


def _stats(v: np.ndarray) -> str:
    v = v[np.isfinite(v)]
    if not v.size:
        return "n/a"
    lo, med, hi = np.percentile(v, [10, 50, 90])
    return f"{med:.3g} <small>[{lo:.3g}, {hi:.3g}]</small>"


def write_report(
    sweep_dir: str | Path,
    out: str | Path | None = None,
    *,
    kind: str = "box",
    dpi: float = plots.DPI,
) -> Path:
    """Draw the report of the sweep in ``sweep_dir``; return the path of ``index.html``.

    Parameters
    ----------
    sweep_dir : str or Path
        A directory written by :func:`~teleopsim.sweeps.run_sweep` (complete or not).
    out : str or Path, optional
        Where to write (default ``sweep_dir/report``).
    kind : {"box", "violin"}
        Style of the distributions.
    dpi : float
        Resolution of the PNG files (:data:`teleopsim.plots.DPI` by default).

    Raises
    ------
    ParameterError
        If ``sweep_dir`` is not a sweep directory or holds no finished run.
    """

    root = Path(sweep_dir)
    meta = SweepStore(root).read_spec()
    if meta is None:
        raise ParameterError("DIR", "must be a sweep directory (no sweep.json in it)", str(root))
    spec = meta["spec"]
    table = read_table(root)
    n = len(table["run"])
    if n == 0:
        raise ParameterError("DIR", "holds no finished run yet", str(root))
    outdir = Path(out) if out is not None else root / "report"
    outdir.mkdir(parents=True, exist_ok=True)
    status = np.array(table["status"], dtype=object)
    ok = status == "ok"
    gcol = _group_column(spec)
    glabels = [str(g) for g in table[gcol]]
    groups = list(dict.fromkeys(glabels))
    garr = np.array(glabels, dtype=object)

    def col(name: str, only_ok: bool = True) -> np.ndarray:
        v = np.array(
            [math.nan if x is None else float(x) for x in table.get(name, [None] * n)], dtype=float
        )
        return np.where(ok, v, np.nan) if only_ok else v

    figures: list[tuple[str, str]] = []
    # distributions
    dist = {
        g: {c: col(c)[garr == g] for c, _ in DISTRIBUTION_METRICS if c in table} for g in groups
    }
    metrics = [(c, lab) for c, lab in DISTRIBUTION_METRICS if c in table]
    h = plots.plot_sweep_distributions(
        dist, metrics, kind=kind, log=_LOG, title=f"{spec['id']}: {n} runs ({int(ok.sum())} ok)"
    )
    h.figure.savefig(outdir / "distributions.png", dpi=dpi)
    figures.append(
        (
            "distributions.png",
            "Distributions over the finished runs per group (failed runs and settling times "
            "never reached are counted as n/a under each box).",
        )
    )
    # cells
    grid = _grid_axes(spec)
    cells = np.array(table["cell"], dtype=int)
    n_cells = 1
    if grid:
        n_cells = (
            len(grid[0]["values"])
            if spec["combine"] == "zip"
            else math.prod(len(a["values"]) for a in grid)
        )
    labels = []
    for c in range(n_cells):
        idx = _cell_index(spec, c)
        labels.append(
            " / ".join(_axis_labels(a)[i] for a, i in zip(grid, idx, strict=True)) or "all runs"
        )
    fails = [int(np.sum((cells == c) & ~ok)) for c in range(n_cells)]
    totals = [int(np.sum(cells == c)) for c in range(n_cells)]
    if len(grid) == 2 and spec["combine"] == "product":
        ya, xa = grid
        ny, nx = len(ya["values"]), len(xa["values"])
        panels: dict[str, np.ndarray] = {}
        for name, lab in _HEAT_METRICS:
            if name not in table:
                continue
            v = col(name)
            arr = np.full((ny, nx), np.nan)
            for cell in range(n_cells):
                i, j = _cell_index(spec, cell)
                sel = v[cells == cell]
                sel = sel[np.isfinite(sel)]
                if sel.size:
                    arr[i, j] = float(np.median(sel))
            panels[lab] = arr
        rate = np.full((ny, nx), np.nan)
        for cell in range(n_cells):
            i, j = _cell_index(spec, cell)
            if totals[cell]:
                rate[i, j] = fails[cell] / totals[cell]
        panels["failure rate"] = rate
        logged = [lab for name, lab in _HEAT_METRICS if name in _LOG]
        h = plots.plot_sweep_heatmaps(
            panels,
            _axis_labels(xa),
            _axis_labels(ya),
            x_name=str(xa["name"]),
            y_name=str(ya["name"]),
            log=logged,
            limits={"failure rate": (0.0, 1.0)},
            cols=1 if nx > 8 else 2,
            title=f"{spec['id']}: medians per cell",
        )
        h.figure.savefig(outdir / "heatmap.png", dpi=dpi)
        figures.append(
            ("heatmap.png", "Medians over the finished runs of each cell (grey: none finite).")
        )
    h = plots.plot_failure_rate(
        labels, fails, totals, x_name=" / ".join(str(a["name"]) for a in grid) or ""
    )
    h.figure.savefig(outdir / "failure_rate.png", dpi=dpi)
    figures.append(("failure_rate.png", "Runs that diverged, had an invalid draw or an error."))
    # sensitivity to drawn parameters
    drawn = [a for a in spec["axes"] if "dist" in a and a["dist"] != "integers"][:4]
    if drawn:
        xs = {
            str(a["name"]): {g: col(str(a["name"]), only_ok=False)[garr == g] for g in groups}
            for a in drawn
        }
        ys = {
            lab: {g: col(c)[garr == g] for g in groups}
            for c, lab in (
                ("slave.settling_time", "slave settling time (s)"),
                ("slave.late_rms", "slave late RMS error (rad)"),
                ("payload.peak_error", "peak payload error (rad)"),
            )
            if c in table
        }
        h = plots.plot_sweep_scatter(
            xs,
            ys,
            log_y=["slave late RMS error (rad)", "peak payload error (rad)"],
            title=f"{spec['id']}: metrics against the drawn parameters",
        )
        h.figure.savefig(outdir / "sensitivity.png", dpi=dpi)
        figures.append(("sensitivity.png", "Each finished run: a metric against a drawn value."))
    page = _html(spec, table, groups, garr, status, figures, col, n_cells, fails, totals, labels)
    path = outdir / "index.html"
    path.write_text(page)
    return path


def _html(
    spec: dict[str, Any],
    table: dict[str, list[Any]],
    groups: Sequence[str],
    garr: np.ndarray,
    status: np.ndarray,
    figures: list[tuple[str, str]],
    col: Any,
    n_cells: int,
    fails: list[int],
    totals: list[int],
    labels: list[str],
) -> str:
    esc = html.escape
    n = len(status)
    expected = int(spec.get("n_runs", n))
    parts = [
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>",
        f"<title>{esc(spec['id'])}: sweep report</title><style>{_CSS}</style></head><body>",
        f"<h1>Sweep <code>{esc(spec['id'])}</code></h1>",
        f"<p>{esc(spec.get('description', ''))}</p>",
        f"<p>{n} of {expected} runs finished"
        + ("" if n == expected else " (the sweep is incomplete: rerun it to resume)")
        + f"; {int(np.sum(status != 'ok'))} did not finish ok. Seed {spec['seed']}, "
        f"{n_cells} cells x {spec['runs']} draws.</p>",
        "<h2>Summary per group</h2>",
        "<p>Median and, in brackets, the 10 % and 90 % quantiles over the runs that finished "
        "ok; n/a where no value is finite (e.g. never settled).</p>",
    ]
    mets = [(c, lab) for c, lab in DISTRIBUTION_METRICS if c in table]
    head = "".join(f"<th>{esc(lab)}</th>" for _, lab in mets)
    parts.append(
        f"<table><tr><th class='l'>group</th><th>runs</th><th>ok</th><th>diverged</th>"
        f"<th>invalid</th><th>error</th>{head}</tr>"
    )
    for g in groups:
        sel = garr == g
        st = Counter(status[sel])
        cells = "".join(f"<td>{_stats(col(c)[sel])}</td>" for c, _ in mets)
        parts.append(
            f"<tr><td class='l'>{esc(g)}</td><td>{int(sel.sum())}</td><td>{st['ok']}</td>"
            f"<td>{st['diverged']}</td><td>{st['invalid']}</td><td>{st['error']}</td>{cells}</tr>"
        )
    parts.append("</table>")
    if n_cells > 1:
        parts.append("<h2>Cells</h2><table><tr><th class='l'>cell</th><th>runs</th>")
        parts.append("<th>failed</th></tr>")
        for c in range(n_cells):
            parts.append(
                f"<tr><td class='l'>{esc(labels[c])}</td><td>{totals[c]}</td>"
                f"<td>{fails[c]}</td></tr>"
            )
        parts.append("</table>")
    parts.append("<h2>Figures</h2>")
    for name, caption in figures:
        parts.append(
            f"<figure><img src='{esc(name)}' alt='{esc(name)}'>"
            f"<figcaption>{esc(caption)}</figcaption></figure>"
        )
    msgs: Counter[str] = Counter()
    example: dict[str, str] = {}
    for m, s in zip(table["message"], status, strict=True):
        if s != "ok" and m:
            kind = _NUMBER.sub("#", str(m))  # "diverged at t = # s": one line per kind
            msgs[kind] += 1
            example.setdefault(kind, str(m))
    if msgs:
        parts.append("<h2>Failure messages</h2><table><tr><th class='l'>message (an example)")
        parts.append("</th><th>runs</th></tr>")
        for kind, k in msgs.most_common(12):
            parts.append(f"<tr><td class='l'>{esc(example[kind])}</td><td>{k}</td></tr>")
        parts.append("</table>")
    parts.append(
        "<p><small>Table: <code>results.parquet</code> (or <code>results.csv</code>) in the "
        "sweep directory; every run with its parameters, seed, status and metrics.</small></p>"
    )
    parts.append("</body></html>")
    return "\n".join(parts) + "\n"
