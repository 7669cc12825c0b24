"""``teleopsim tune``: objective expressions, parameters and bounds, a tiny seeded search."""

from __future__ import annotations

import contextlib
import csv
import io
import json
import math
import shlex
from pathlib import Path

import pytest

from teleopsim import ParameterError, load_scenario
from teleopsim.cli import EXIT_INPUT, EXIT_OK, main
from teleopsim.sweeps.tune import (
    Objective,
    TuneParam,
    _bound_warnings,
    parse_params,
    score,
    tune,
)

DRAWS = """
id = "tune-draws-v1"
seed = 9
runs = 2
[[axes]]
key = "payload.0.time"
dist = "uniform"
low = 0.1
high = 0.4
[[axes]]
key = "base"
values = ["paper-anftsmc-v1"]
"""
SHORT = ["--set", "simulation.t_end=0.5", "--set", "metrics.late_window=0.2"]
SHORT_SETS = {"simulation.t_end": 0.5, "metrics.late_window": 0.2}
BOTH = "master.late_rms + slave.late_rms + 1e-6 * slave.chattering"


def read_history(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as fh:
        return list(csv.DictReader(fh))


# ----------------------------------------------------------------------------- objective
def test_objective_evaluates_metric_expressions():
    f = Objective("slave.late_rms + 0.5 * max(slave.chattering, 2) - log10(100)")
    assert f.names == ["slave.late_rms", "slave.chattering"]
    assert f({"slave.late_rms": 1.0, "slave.chattering": 4.0}) == pytest.approx(1.0)
    assert math.isnan(f({"slave.late_rms": math.nan, "slave.chattering": 4.0}))
    assert Objective("payload.peak_error").names == ["payload.peak_error"]


@pytest.mark.parametrize(
    "text",
    [
        "slave.late_rmss",
        "slave.late_rms +",
        "__import__('os')",
        "slave.late_rms if 1 else 2",
        "'a'",
        "slave.late_rms < 1",
        "(1).real",
        "sum([slave.late_rms])",
    ],
)
def test_objective_rejects_anything_else(text):
    with pytest.raises(ParameterError) as info:
        Objective(text)
    assert info.value.field == "--objective"


# ----------------------------------------------------------------------------- parameters
def test_params_short_names_mean_both_arms_and_bounds_parse():
    sc = load_scenario("paper-anftsmc-v1").to_dict()
    ps = parse_params("K,gamma_0", "K=0.5:20:log,gamma_0=1:100", sc)
    assert [p.keys for p in ps] == [
        ("master.controller.K", "slave.controller.K"),
        ("master.controller.gamma_0", "slave.controller.gamma_0"),
    ]
    assert ps[0].log and ps[0].bounds == (math.log10(0.5), math.log10(20.0))
    assert ps[0].value(ps[0].coord(3.0)) == pytest.approx(3.0)
    (p,) = parse_params("slave.controller.K=1:5", None, sc)
    assert p.keys == ("slave.controller.K",) and (p.low, p.high, p.log) == (1.0, 5.0, False)
    (p,) = parse_params("K=1:5", None, sc, arm="slave")
    assert p.keys == ("slave.controller.K",)


@pytest.mark.parametrize(
    ("params", "bounds", "field"),
    [
        ("K", None, "--bounds"),
        ("K=5:1", None, "--params"),
        ("K=0:1:log", None, "--params"),
        ("K=a:b", None, "--params"),
        ("Kx=1:2", None, "--params"),
        ("c0=1:2", None, "--params"),  # an NFTSMC gain, not ANFTSMC's
        ("K", "K=1:2,a=0:1", "--bounds"),
        ("K=1:2,K=1:3", None, "--params"),
        ("trajectory.kind=1:2", None, "--params"),
    ],
)
def test_bad_params_and_bounds(params, bounds, field):
    sc = load_scenario("paper-anftsmc-v1").to_dict()
    with pytest.raises(ParameterError) as info:
        parse_params(params, bounds, sc)
    assert info.value.field == field


def test_bounds_giving_invalid_scenarios_fail_before_running(tmp_path, capsys):
    args = ["tune", "paper-anftsmc-v1", *SHORT, "--params", "alpha=1.2:2.5"]
    args += ["--objective", BOTH, "--out", str(tmp_path / "t"), "--workers", "1"]
    rc = main(args)
    err = capsys.readouterr().err
    assert rc == EXIT_INPUT and err.startswith("error: --bounds: must give valid scenarios")
    assert not (tmp_path / "t").exists()


# ----------------------------------------------------------------------------- the search
@pytest.fixture(scope="module")
def tuned(tmp_path_factory) -> tuple[Path, Path, str]:
    tmp = tmp_path_factory.mktemp("tune")
    draws = tmp / "draws.toml"
    draws.write_text(DRAWS)
    out = tmp / "out"
    args = ["tune", "paper-anftsmc-v1", *SHORT, "--params", "K", "--bounds", "K=0.5:20:log"]
    args += ["--objective", BOTH, "--sweep", str(draws)]
    args += ["--maxiter", "1", "--popsize", "2", "--seed", "4", "--workers", "1", "--quiet"]
    stdout = io.StringIO()
    with contextlib.redirect_stdout(stdout):
        rc = main([*args, "--out", str(out)])
    assert rc == EXIT_OK
    return out, draws, stdout.getvalue()


def test_tune_writes_a_runnable_best_scenario_and_the_history(tuned, capsys):
    out, _, _ = tuned
    summary = json.loads((out / "tune.json").read_text())
    hist = read_history(out / "history.csv")
    # baseline, the initial population (5, scipy's minimum) and one generation of 5
    assert len(hist) == summary["evaluations"] == 11
    assert hist[0]["kind"] == "baseline" and float(hist[0]["K"]) == 2.0
    assert all(r["runs"] == "2" for r in hist)  # every candidate on the same two draws
    objs = [float(r["objective"]) for r in hist]
    assert summary["best_objective"] == min(objs) <= summary["baseline_objective"]
    best_k = summary["best"]["K"]
    assert 0.5 <= best_k <= 20.0
    sc = load_scenario(out / "best.toml")
    assert sc.id == "paper-anftsmc-v1-tuned"
    assert sc.master.controller.K == sc.slave.controller.K == best_k
    assert sc.simulation.t_end == 0.5  # the tuned scenario, --set included, written in full
    assert sc.payload[0].time == 5.0  # the draws belong to the batch, not to the scenario
    assert main(["run", str(out / "best.toml"), "--out", str(out / "run"), "--no-plots"]) == 0
    capsys.readouterr()


def test_tune_is_repeatable_and_parallel_gives_the_same_search(tuned, tmp_path):
    out, draws, _ = tuned
    sc = load_scenario("paper-anftsmc-v1", SHORT_SETS)
    params = parse_params("K=0.5:20:log", None, sc.to_dict())
    res = tune(
        sc,
        params,
        BOTH,
        tmp_path / "pool",
        sweep=draws,
        maxiter=1,
        popsize=2,
        seed=4,
        workers=2,
        executor="pool",
    )
    a = read_history(out / "history.csv")
    b = read_history(tmp_path / "pool" / "history.csv")
    assert a == b  # the same candidates and the same objectives, bit for bit
    assert res.runs == 22 and res.evaluations == 11


def test_runs_needs_a_sweep(tmp_path, capsys):
    args = ["tune", "paper-anftsmc-v1", *SHORT, "--params", "K=1:2", "--objective", "slave.rms"]
    rc = main([*args, "--arm", "slave", "--runs", "4", "--out", str(tmp_path / "t")])
    assert rc == EXIT_INPUT and "--runs" in capsys.readouterr().err


# ----------------------------------------------------------------------------- trust
@pytest.mark.parametrize(
    ("params", "arm", "objective", "blind"),
    [
        ("K=0.5:20:log", "both", "slave.late_rms + 1e-8 * slave.chattering", "master"),
        ("slave.controller.K=1:5", "both", "master.late_rms", "slave"),
        ("K=1:5", "master", "slave.late_rms + mismatch.late_rms", "master"),
        ("trajectory.frequency=0.5:2", "both", "slave.late_rms", "master"),
    ],
)
def test_an_objective_blind_to_a_moved_arm_is_refused_before_running(
    tmp_path, params, arm, objective, blind
):
    sc = load_scenario("paper-anftsmc-v1", SHORT_SETS)
    ps = parse_params(params, None, sc.to_dict(), arm)
    with pytest.raises(ParameterError) as info:
        tune(sc, ps, objective, tmp_path / "t", workers=1)
    assert info.value.field == "--objective" and info.value.value == objective
    assert f"moves the {blind}" in info.value.requirement
    assert not (tmp_path / "t").exists()


def test_cli_refuses_the_slave_only_objective_on_both_arms_in_one_line(tmp_path, capsys):
    # the README's old example: --arm both, a slave-only objective
    args = ["tune", "paper-anftsmc-v1", *SHORT, "--params", "K=0.5:20:log"]
    args += ["--objective", "slave.late_rms + 1e-8 * slave.chattering"]
    rc = main([*args, "--out", str(tmp_path / "t"), "--workers", "1"])
    err = capsys.readouterr().err
    assert rc == EXIT_INPUT and len(err.strip().splitlines()) == 1
    assert err.startswith("error: --objective: must score every arm whose parameters move")
    assert not (tmp_path / "t").exists()


def test_tune_prints_best_and_baseline_scores_of_the_same_batch(tuned):
    out, _, stdout = tuned
    summary = json.loads((out / "tune.json").read_text())
    hist = read_history(out / "history.csv")
    best = min(hist, key=lambda r: float(r["objective"]))
    lines = stdout.splitlines()
    best_line = next(ln for ln in lines if ln.startswith("best K = "))
    assert f"objective {summary['best_objective']:.6g}" in best_line
    assert f"baseline {summary['baseline_objective']:.6g}" in best_line
    table = [ln.split() for ln in lines if ln.startswith("  ")]
    assert table[0] == ["baseline", "best"]
    rows = {" ".join(t[:-2]): t[-2:] for t in table[1:]}
    scores = [summary["baseline_objective"], summary["best_objective"]]
    assert rows["objective"] == [f"{v:.6g}" for v in scores]
    for name in ("master.late_rms", "slave.late_rms", "slave.chattering"):
        col = f"mean {name}"
        assert rows[col] == [f"{float(hist[0][col]):.6g}", f"{float(best[col]):.6g}"]


def test_best_toml_records_its_batch_and_a_command_that_rescores_it(tuned, capsys):
    out, draws, _ = tuned
    summary = json.loads((out / "tune.json").read_text())
    header = [ln for ln in (out / "best.toml").read_text().splitlines() if ln.startswith("#")]
    assert any(f"sweep {draws.resolve()} (seed 9), 2 draw(s)" in ln for ln in header)
    (cmd,) = [ln.removeprefix("# re-score: ") for ln in header if ln.startswith("# re-score: ")]
    assert cmd == summary["rescore"]
    argv = shlex.split(cmd)
    assert argv[:3] == ["teleopsim", "tune", str(out / "best.toml")]
    capsys.readouterr()
    assert main([*argv[1:], "--workers", "1"]) == EXIT_OK
    printed = capsys.readouterr().out
    assert printed.startswith("score of paper-anftsmc-v1-tuned: ")
    assert f"objective {summary['best_objective']:.6g} (mean over 2 run(s)" in printed
    # through the API: the same number, bit for bit
    again = score(
        load_scenario(out / "best.toml"), BOTH, sweep=draws, runs=2, workers=1, executor="pool"
    )
    assert again.objective == summary["best_objective"] and again.runs == 2


def test_baseline_is_the_scenarios_own_values_even_when_the_arms_differ(tmp_path):
    # K = 2 on the master and 3 on the slave: the baseline must score exactly that scenario
    sc = load_scenario("paper-anftsmc-v1", {**SHORT_SETS, "slave.controller.K": 3.0})
    ps = parse_params("K=0.5:20:log", None, sc.to_dict())
    res = tune(sc, ps, BOTH, tmp_path / "t", maxiter=0, popsize=1, workers=1, executor="pool")
    assert res.baseline == score(sc, BOTH, workers=1, executor="pool").objective
    assert res.history[0]["kind"] == "baseline" and res.baseline_terms["slave.late_rms"] > 0


def test_a_best_value_on_a_bound_is_warned_about():
    lin, log = TuneParam("a", ("x",), 0.0, 10.0), TuneParam("K", ("y",), 0.5, 20.0, log=True)
    assert _bound_warnings([lin, log], {"a": 5.0, "K": 3.0}) == []
    (w,) = _bound_warnings([lin, log], {"a": 9.95, "K": 3.0})
    assert w.startswith("a = 9.95 sits on or beyond the upper bound of [0, 10]")
    (w,) = _bound_warnings([lin, log], {"a": 5.0, "K": 0.51})
    assert "lower bound of [0.5, 20]" in w and "widen --bounds" in w
    # a baseline outside the box that won
    (w,) = _bound_warnings([log], {"K": 40.0})
    assert "upper bound" in w


def test_params_or_score_is_required_and_score_takes_no_params(tmp_path, capsys):
    base = ["tune", "paper-anftsmc-v1", *SHORT, "--objective", BOTH, "--workers", "1"]
    assert main(base) == EXIT_INPUT
    assert capsys.readouterr().err.startswith("error: --params: must name what to tune")
    assert main([*base, "--score", "--params", "K=1:2"]) == EXIT_INPUT
    assert "--params: must not be given with --score" in capsys.readouterr().err


def test_a_tuned_key_set_by_the_sweeps_overrides_is_refused(tmp_path):
    draws = tmp_path / "draws.toml"
    draws.write_text(DRAWS + '[overrides]\n"slave.controller.K" = 3.0\n')
    sc = load_scenario("paper-anftsmc-v1", SHORT_SETS)
    ps = parse_params("K=0.5:20:log", None, sc.to_dict())
    with pytest.raises(ParameterError) as info:
        tune(sc, ps, BOTH, tmp_path / "t", sweep=draws, workers=1)
    assert info.value.field == "--params" and info.value.value == "slave.controller.K"
    assert not (tmp_path / "t").exists()
