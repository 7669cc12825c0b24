"""Tests of :mod:`teleopsim.plots`: files written, what the figures draw, decimation, lazy import.

The simulations are short (3 s) and shared by the whole session; the paper's payload at 5 s is
moved inside the horizon (and a master payload added) so that payload markers can be checked.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import matplotlib
import matplotlib.image
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import teleopsim as ts
from teleopsim import plots

T_END = 3.0
PAYLOADS = [
    {"arm": "slave", "mass": 0.1, "time": 1.5},
    {"arm": "master", "mass": 0.05, "time": 2.25},
]
EXPECTED = [
    "positions_master",
    "positions_slave",
    "errors",
    "sliding",
    "phase_master",
    "phase_slave",
    "torques",
    "estimates",
    "delay_masses",
]
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _run(scenario_id: str, **overrides: object) -> ts.SimulationResult:
    sc = ts.load_scenario(scenario_id, {"payload": PAYLOADS, **overrides}, simulation__t_end=T_END)
    res = ts.simulate(sc)
    assert res.ok, res.message
    return res


@pytest.fixture(scope="session")
def anftsmc() -> ts.SimulationResult:
    return _run("paper-anftsmc-v1")


@pytest.fixture(scope="session")
def nftsmc() -> ts.SimulationResult:
    return _run("paper-nftsmc-v1")


@pytest.fixture(scope="session")
def mixed() -> ts.SimulationResult:
    """Master under PD (no surface, no adaptive state), slave under ANFTSMC."""
    return _run("paper-anftsmc-v1", **{"master.controller.kind": "pd"})


def _sig(x: np.ndarray, p: float) -> np.ndarray:
    return np.abs(x) ** p * np.sign(x)


def _payload_times(handles: plots.PlotHandles, axes: object) -> list[float]:
    """x positions of the payload lines drawn on one Axes."""
    out = []
    for line in axes.get_lines():  # type: ignore[attr-defined]
        if line.get_gid() == "payload":
            x = np.asarray(line.get_xdata(), dtype=float)
            assert x[0] == x[1]  # vertical
            assert line.get_label() == "payload"
            out.append(float(x[0]))
    assert all(line.get_gid() == "payload" for line in handles.lines["payload"])
    return sorted(out)


# --------------------------------------------------------------------- files
def _check_png(path: Path) -> None:
    data = path.read_bytes()
    assert data[:8] == PNG_MAGIC, path
    img = matplotlib.image.imread(path)
    rgb = img[..., :3]
    assert rgb.var() > 0, f"{path.name} is blank"
    # more than a title: at least 2 % of the pixels are not white (lines, frames, labels)
    assert np.mean(rgb.min(axis=-1) < 0.9) > 0.02, f"{path.name} is almost empty"


def test_save_figures_writes_every_figure(anftsmc: ts.SimulationResult, tmp_path: Path) -> None:
    paths = plots.save_figures(anftsmc, tmp_path / "new" / "dir")
    assert [p.name for p in paths] == [f"{name}.png" for name in EXPECTED]
    for p in paths:
        assert p.is_file() and p.stat().st_size > 0
        _check_png(p)


def test_saved_figures_are_150_dpi_by_default(anftsmc: ts.SimulationResult, tmp_path: Path) -> None:
    from PIL import Image

    from teleopsim.sweeps.report import write_report

    paths = plots.save_figures(anftsmc, tmp_path)
    for p in paths:
        with Image.open(p) as img:
            assert img.info["dpi"] == pytest.approx((150, 150), abs=0.05), p.name
            assert img.size[0] == 7 * 150, p.name  # the figures are 7 in wide
    # the sweep report and the reproduce report draw at the same resolution
    import inspect

    assert inspect.signature(write_report).parameters["dpi"].default == plots.DPI == 150


def test_heatmap_labels_tell_close_cells_apart() -> None:
    panels = {
        "settling (s)": np.array([[2.97, 3.03], [3.0, np.nan]]),
        "rms (rad)": np.array([[1.2e-3, 1.3e-3], [5.0e-3, 2.0e-2]]),
        "same": np.array([[3.0, 3.0], [3.0, 3.0]]),
    }
    h = plots.plot_sweep_heatmaps(panels, ["a", "b"], ["c", "d"], x_name="x", y_name="y")
    labels = [[t.get_text() for t in a.texts] for a in h.axes.flat[:3]]
    assert labels[0] == ["2.97", "3.03", "3", "n/a"]
    assert labels[1] == ["1.2e-3", "1.3e-3", "5e-3", "0.02"]  # two digits suffice
    assert labels[2] == ["3"] * 4


def test_save_figures_formats_and_dpi(nftsmc: ts.SimulationResult, tmp_path: Path) -> None:
    paths = plots.save_figures(nftsmc, tmp_path, formats=("png", "svg"), dpi=50)
    names = [p.name for p in paths]
    assert "estimates.png" not in names and "estimates.svg" not in names  # not adaptive
    expected = [n for n in EXPECTED if n != "estimates"]
    assert names == [f"{n}.{fmt}" for n in expected for fmt in ("png", "svg")]
    assert all(p.is_file() for p in paths)
    assert (tmp_path / "errors.svg").read_text().lstrip().startswith("<?xml")
    # the figure is 7 in wide: 350 px at 50 dpi
    assert matplotlib.image.imread(tmp_path / "errors.png").shape[1] == 350


def test_save_figures_rejects_bad_arguments(nftsmc: ts.SimulationResult, tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="formats"):
        plots.save_figures(nftsmc, tmp_path, formats=("png", "docx"))
    with pytest.raises(ValueError, match="formats"):
        plots.save_figures(nftsmc, tmp_path, formats=())
    with pytest.raises(ValueError, match="dpi"):
        plots.save_figures(nftsmc, tmp_path, dpi=0)
    assert not list(tmp_path.iterdir())  # validated before anything is written


# --------------------------------------------------------------------- content
def test_estimates_only_for_adaptive_arms(
    anftsmc: ts.SimulationResult, nftsmc: ts.SimulationResult, mixed: ts.SimulationResult
) -> None:
    assert plots.plot_estimates(nftsmc) is None
    both = plots.plot_estimates(anftsmc)
    assert both is not None and set(both.lines) == {"master", "slave", "payload"}
    assert both.axes.shape == (3, 1)
    for a, arm in enumerate(("master", "slave")):
        for k, line in enumerate(both.lines[arm]):
            np.testing.assert_array_equal(line.get_ydata(), anftsmc.chat[a, :, k])
    only = plots.plot_estimates(mixed)
    assert only is not None and "master" not in only.lines and len(only.lines["slave"]) == 3


@pytest.mark.parametrize("which", ["anftsmc", "nftsmc"])
@pytest.mark.parametrize("arm", ["master", "slave"])
def test_switching_curve_lies_on_the_surface(
    which: str, arm: str, request: pytest.FixtureRequest
) -> None:
    res = request.getfixturevalue(which)
    ctrl = res.scenario.arm(arm).controller
    assert ctrl.kind == which
    h = plots.plot_phase(res, arm)
    curves = h.lines["switching_curve"]
    assert len(curves) == res.q.shape[2]
    e1_data = res.error(arm)
    for j, line in enumerate(curves):
        assert line.get_gid() == "switching_curve" and line.axes is h.axes[0, j]
        e1 = np.asarray(line.get_xdata(), dtype=float)
        e2 = np.asarray(line.get_ydata(), dtype=float)
        s = e1 + ctrl.K1 * _sig(e1, ctrl.beta) + ctrl.K2 * _sig(e2, ctrl.alpha)
        # s is a difference of terms of size |e1| + K1 |e1|^beta (up to ~30 here): 1e-9 of it
        # is ~1e6 ulps, plenty for the two roundings of sig^(1/alpha) and sig^alpha
        scale = 1.0 + np.abs(e1) + ctrl.K1 * np.abs(e1) ** ctrl.beta
        assert np.all(np.abs(s) <= 1e-9 * scale)
        # the curve spans the data's e1 on both sides of the origin and passes through it
        assert e1.min() <= min(-np.abs(e1_data[:, j]).max(), 0.0)
        assert e1.max() >= np.abs(e1_data[:, j]).max()
        assert np.any(e1 == 0.0) and e2[e1 == 0.0][0] == 0.0
        # the trajectory drawn is (e1, e2) of the data
        traj = h.lines["trajectory"][j]
        assert np.isin(np.asarray(traj.get_xdata()), e1_data[:, j]).all()


def test_no_switching_curve_without_a_surface(mixed: ts.SimulationResult) -> None:
    h = plots.plot_phase(mixed, "master")  # PD
    assert "switching_curve" not in h.lines
    assert not [
        ln for a in h.axes.flat for ln in a.get_lines() if ln.get_gid() == "switching_curve"
    ]
    assert len(plots.plot_phase(mixed, "slave").lines["switching_curve"]) == 2


def test_payload_lines_at_payload_times(anftsmc: ts.SimulationResult) -> None:
    t_slave, t_master = 1.5, 2.25
    pos_s = plots.plot_positions(anftsmc, "slave")
    pos_m = plots.plot_positions(anftsmc, "master")
    for a in pos_s.axes.flat:
        assert _payload_times(pos_s, a) == [t_slave]
    for a in pos_m.axes.flat:
        assert _payload_times(pos_m, a) == [t_master]
    # shared axes show every payload; per-arm columns only their own
    for h in (plots.plot_errors(anftsmc), plots.plot_delay_and_masses(anftsmc)):
        for a in h.axes.flat:
            assert _payload_times(h, a) == [t_slave, t_master]
    for h in (plots.plot_torques(anftsmc), plots.plot_sliding(anftsmc)):
        for a in h.axes[:, 0]:
            assert _payload_times(h, a) == [t_master]
        for a in h.axes[:, 1]:
            assert _payload_times(h, a) == [t_slave]
    # the top axes carry the text label
    texts = [t.get_text() for t in pos_s.axes[0, 0].texts if t.get_gid() == "payload_label"]
    assert texts == ["payload"]
    # the true slave tip mass steps by the payload mass at the payload instant
    m = anftsmc.mass[1, :, -1]
    k = np.searchsorted(anftsmc.t, t_slave)
    assert m[k + 1] - m[k - 1] == pytest.approx(0.1, abs=1e-3)


def test_titles_name_the_scenario(anftsmc: ts.SimulationResult) -> None:
    handles = [
        plots.plot_positions(anftsmc, "master"),
        plots.plot_errors(anftsmc),
        plots.plot_sliding(anftsmc),
        plots.plot_phase(anftsmc, "slave"),
        plots.plot_torques(anftsmc),
        plots.plot_estimates(anftsmc),
        plots.plot_delay_and_masses(anftsmc),
    ]
    for h in handles:
        assert h is not None
        assert anftsmc.scenario.id in h.figure.get_suptitle()
    assert plots.plot_errors(anftsmc, title="").figure.get_suptitle() == ""


def test_positions_show_reference_and_undelayed_master(nftsmc: ts.SimulationResult) -> None:
    h = plots.plot_positions(nftsmc, "slave")
    assert h.axes.shape == (2, 1)
    for j in range(2):
        np.testing.assert_array_equal(h.lines["q"][j].get_ydata(), nftsmc.q[1, :, j])
        np.testing.assert_array_equal(h.lines["reference"][j].get_ydata(), nftsmc.qr[1, :, j])
        np.testing.assert_array_equal(h.lines["master"][j].get_ydata(), nftsmc.q[0, :, j])
        assert h.lines["master"][j].get_linestyle() == "--"
        assert h.axes[j, 0].get_ylabel() == f"$q_{j + 1}$ (rad)"
    assert h.axes[-1, 0].get_xlabel() == "$t$ (s)"
    assert "master" not in plots.plot_positions(nftsmc, "master").lines
    # consistent arm colours across figures
    tq = plots.plot_torques(nftsmc)
    assert h.lines["q"][0].get_color() == tq.lines["slave"][0].get_color()
    assert h.lines["master"][0].get_color() == tq.lines["master"][0].get_color()


def test_errors_band_and_log_scale(nftsmc: ts.SimulationResult) -> None:
    band = nftsmc.scenario.metrics.settling_band
    lin = plots.plot_errors(nftsmc)
    assert lin.axes.shape == (2, 2)
    levels = sorted({float(ln.get_ydata()[0]) for ln in lin.lines["band"]})
    assert levels == [-band, band]
    np.testing.assert_array_equal(lin.lines["slave"][1].get_ydata(), nftsmc.error("slave")[:, 1])
    np.testing.assert_array_equal(lin.lines["mismatch"][0].get_ydata(), nftsmc.mismatch[:, 0])
    log = plots.plot_errors(nftsmc, log=True)
    assert all(a.get_yscale() == "log" for a in log.axes.flat)
    assert {float(ln.get_ydata()[0]) for ln in log.lines["band"]} == {band}
    for a in log.axes.flat:
        lo, hi = a.get_ylim()
        assert lo < band < hi
    assert np.all(np.asarray(log.lines["master"][0].get_ydata()) >= 0.0)


def test_draws_into_given_axes(nftsmc: ts.SimulationResult) -> None:
    from matplotlib.figure import Figure

    fig = Figure()
    axes = fig.subplots(2, 2)
    h = plots.plot_torques(nftsmc, ax=axes)
    assert h.figure is fig and h.axes[1, 1] is axes[1, 1]
    assert fig.get_suptitle() == ""  # a caller's figure gets no default title
    with pytest.raises(ValueError, match="ax must hold 4 Axes"):
        plots.plot_torques(nftsmc, ax=axes[0])


def test_bad_arm_is_rejected(nftsmc: ts.SimulationResult) -> None:
    for fn in (plots.plot_positions, plots.plot_phase):
        with pytest.raises(ValueError, match="arm must be 'master' or 'slave', got 'operator'"):
            fn(nftsmc, "operator")


def test_plotting_leaves_rcparams_alone(nftsmc: ts.SimulationResult) -> None:
    before = dict(matplotlib.rcParams)
    plots.plot_errors(nftsmc, log=True)
    assert dict(matplotlib.rcParams) == before


# --------------------------------------------------------------------- decimation
def test_decimation_keeps_extremes_of_a_chattering_signal() -> None:
    rng = np.random.default_rng(20200)
    t = np.linspace(0.0, 20.0, 20001)
    y = np.sin(t) + 0.2 * np.sign(np.sin(500 * t)) + 0.01 * rng.standard_normal(t.size)
    y[7777] = 5.0  # a single-sample spike, which striding would lose
    y[12345] = -4.0
    tk, yk = plots.decimate(t, y, 4000)
    assert len(tk) <= 4000
    assert yk.max() == y.max() == 5.0 and yk.min() == y.min() == -4.0
    assert tk[0] == t[0] and tk[-1] == t[-1] and np.all(np.diff(tk) > 0)
    # the envelope of every bin is kept, so the kept samples bound the signal bin by bin
    idx = plots.decimation_indices(y, 4000)
    np.testing.assert_array_equal(tk, t[idx])
    assert 7777 in idx and 12345 in idx
    # short signals are drawn as they are
    np.testing.assert_array_equal(plots.decimate(t[:300], y[:300], 4000)[1], y[:300])


@settings(max_examples=60, deadline=None)
@given(
    y=hnp.arrays(np.float64, st.integers(1, 3000), elements=st.floats(-1e6, 1e6)),
    max_points=st.integers(4, 700),
)
def test_decimation_bounds_and_extremes(y: np.ndarray, max_points: int) -> None:
    idx = plots.decimation_indices(y, max_points)
    assert len(idx) <= max_points
    assert np.all(np.diff(idx) > 0) and idx[0] == 0 and idx[-1] == len(y) - 1
    assert y[idx].max() == y.max() and y[idx].min() == y.min()


def test_decimation_survives_nan_and_rejects_bad_bounds() -> None:
    y = np.linspace(0.0, 1.0, 10_000)
    y[-1] = np.nan  # the last sample of a diverged run
    idx = plots.decimation_indices(y, 100)
    assert np.nanmax(y[idx]) == np.nanmax(y) and len(idx) <= 100
    with pytest.raises(ValueError, match="max_points"):
        plots.decimation_indices(y, 3)
    with pytest.raises(ValueError, match="max_points"):
        plots.decimate(np.arange(10.0), np.arange(10.0), 2.5)  # type: ignore[arg-type]


def test_drawn_torque_keeps_the_spikes(nftsmc: ts.SimulationResult) -> None:
    h = plots.plot_torques(nftsmc, max_points=400)  # 3001 samples -> decimated
    for a, arm in enumerate(("master", "slave")):
        for j, line in enumerate(h.lines[arm]):
            y = np.asarray(line.get_ydata())
            assert len(y) <= 400
            assert y.max() == nftsmc.u[a, :, j].max() and y.min() == nftsmc.u[a, :, j].min()


# --------------------------------------------------------------------- lazy import
def test_import_does_not_import_matplotlib() -> None:
    code = (
        "import sys, teleopsim, teleopsim.plots; "
        "assert 'matplotlib' not in sys.modules, [m for m in sys.modules if 'matplotlib' in m]"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
