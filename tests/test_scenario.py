"""Scenarios: validation of every input, TOML round trips, overrides, delay traces, seeds."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import tomli_w

import teleopsim
from teleopsim import ParameterError, load_scenario, simulate
from teleopsim.channels.delays import PiecewiseLinearDelay
from teleopsim.controllers.laws import ANFTSMC, CONTROLLERS, NFTSMC, PDGravity
from teleopsim.sim.scenario import (
    Scenario,
    apply_overrides,
    parse_value,
    scenario_from_dict,
)
from teleopsim.sim.simulate import pack
from teleopsim.uncertainty import RandomMassUncertainty

IDS = ("paper-anftsmc-v1", "paper-nftsmc-v1")
ANF = "paper-anftsmc-v1"
NF = "paper-nftsmc-v1"
ORDER = "T'(t) < 1"  # the delay-order requirement (T >= 0 and T' < 1)

# The built-in scenarios pick up their payload at t = 5 s, so a short horizon must move it.
SHORT = {"simulation.t_end": 0.5, "payload.0.time": 0.25}


def assert_names(err: ParameterError, field: str, value: Any = None, requirement: str = "") -> None:
    """``err`` names ``field`` exactly, a non-empty requirement and the value received."""
    assert err.field == field
    assert err.requirement
    assert requirement in err.requirement
    msg = str(err)
    assert msg.startswith(f"{field}: ")
    assert err.requirement in msg
    assert msg.endswith(f", got {err.value!r}")
    if value is not None:
        if isinstance(value, float) and math.isnan(value):
            assert isinstance(err.value, float) and math.isnan(err.value)
        else:
            assert err.value == value


# ----------------------------------------------------------------------------- bad input
BAD = [
    # (override key, value, field named by the error, requirement substring, value reported)
    ("master.model.m1", -1, "master.model.m1", "> 0", -1),
    ("slave.model.m2", 0.0, "slave.model.m2", "> 0", 0.0),
    ("slave.model.l1", -0.5, "slave.model.l1", "> 0", -0.5),
    ("slave.controller.alpha", 2.5, "slave.controller.alpha", "(1, 2)", 2.5),
    ("master.controller.alpha", 1.0, "master.controller.alpha", "(1, 2)", 1.0),
    ("master.controller.alpha", 2.0, "master.controller.alpha", "(1, 2)", 2.0),
    ("slave.controller.beta", 1.5, "slave.controller.beta", "> alpha", 1.5),
    ("master.controller.beta", 1.2, "master.controller.beta", "> alpha", 1.2),
    ("slave.controller.K1", 0.0, "slave.controller.K1", "> 0", 0.0),
    ("slave.controller.gamma_1", -1.0, "slave.controller.gamma_1", ">= 0", -1.0),
    (  # cross-field: c0_init above c_max (projection on)
        "slave.controller",
        {"kind": "anftsmc", "c_max": 2.0, "c0_init": 5.0},
        "slave.controller.c0_init",
        "c_max",
        5.0,
    ),
    # T' >= 1: exponential amplitude * rate (0.5 * 2 = 1 is already too much)
    ("channel.delay.rate", 2.0, "channel.delay", ORDER, None),
    ("channel.delay.rate", 3.0, "channel.delay", ORDER, None),
    (
        "channel.delay",
        {"kind": "sinusoid", "mean": 1.0, "amplitude": 0.5, "frequency": 2.0},
        "channel.delay",
        ORDER,
        None,
    ),
    (
        "channel.delay",
        {"kind": "sinusoid", "mean": 1.0, "amplitude": -0.5, "frequency": 2.5},
        "channel.delay",
        ORDER,
        None,
    ),
    (
        "channel.delay",
        {"kind": "piecewise_linear", "times": [0.0, 1.0, 2.0], "values": [0.5, 0.5, 2.0]},
        "channel.delay",
        "slope",
        None,
    ),
    # T < 0
    ("channel.delay", {"kind": "constant", "value": -0.1}, "channel.delay.value", ">= 0", -0.1),
    ("channel.delay.final", 0.2, "channel.delay.amplitude", "T(0) >= 0", 0.5),
    (
        "channel.delay",
        {"kind": "exponential", "final": -1.0, "amplitude": -2.0, "rate": 0.1},
        "channel.delay.final",
        ">= 0",
        -1.0,
    ),
    (
        "channel.delay",
        {"kind": "sinusoid", "mean": 0.1, "amplitude": 0.2, "frequency": 0.5},
        "channel.delay.mean",
        "T >= 0",
        0.1,
    ),
    (
        "channel.delay",
        {"kind": "piecewise_linear", "times": [0.0, 1.0], "values": [0.5, -0.1]},
        "channel.delay.values[1]",
        ">= 0",
        -0.1,
    ),
    # inf where not allowed
    ("master.controller.K", math.inf, "master.controller.K", "finite", math.inf),
    ("simulation.t_end", math.inf, "simulation.t_end", "finite", math.inf),
    ("master.model.l2", math.inf, "master.model.l2", "finite", math.inf),
    ("channel.delay.final", math.inf, "channel.delay.final", "finite", math.inf),
    ("payload.0.time", math.inf, "payload[0].time", "finite", math.inf),
    ("slave.controller.c_max", -math.inf, "slave.controller.c_max", "> 0", -math.inf),
    # wrong types
    ("slave.controller.K", "3", "slave.controller.K", "number", "3"),
    ("master.model.m1", True, "master.model.m1", "number", True),
    ("simulation.t_end", "1.0", "simulation.t_end", "number", "1.0"),
    ("simulation.substeps", True, "simulation.substeps", "integer", True),
    ("master.q0", "0, 0", "master.q0", "list", "0, 0"),
    ("simulation", 3, "simulation", "table", 3),
    ("payload.0.arm", "both", "payload[0].arm", "'master' or 'slave'", "both"),
    # unknown keys at every level
    ("foo", 1, "foo", "not a known key", 1),
    ("simulation.foo", 1, "simulation.foo", "not a known key", 1),
    ("slave.controller.gamma_9", 1, "slave.controller.gamma_9", "not a known key", 1),
    ("channel.delay.bogus", 1, "channel.delay.bogus", "not a known key", 1),
    ("channel.bogus", 1, "channel.bogus", "not a known key", 1),
    ("master.bogus", 1, "master.bogus", "not a known key", 1),
    ("master.model.bogus", 1, "master.model.bogus", "not a known key", 1),
    ("slave.uncertainty.bogus", 1, "slave.uncertainty.bogus", "not a known key", 1),
    ("slave.disturbance.bogus", 1, "slave.disturbance.bogus", "not a known key", 1),
    ("trajectory.bogus", 1, "trajectory.bogus", "not a known key", 1),
    ("metrics.bogus", 1, "metrics.bogus", "not a known key", 1),
    ("payload.0.bogus", 1, "payload[0].bogus", "not a known key", 1),
    # unknown kinds
    ("slave.controller.kind", "lqr", "slave.controller.kind", "one of", "lqr"),
    ("channel.delay.kind", "gamma", "channel.delay.kind", "one of", "gamma"),
    ("master.uncertainty.kind", "gauss", "master.uncertainty.kind", "one of", "gauss"),
    ("simulation.integrator", "rk45", "simulation.integrator", "one of", "rk45"),
    ("simulation.controller_mode", "foh", "simulation.controller_mode", "one of", "foh"),
    ("master.model.kind", "scara", "master.model.kind", "one of", "scara"),
    ("master.model.preset", "puma", "master.model.preset", "one of", "puma"),
    ("slave.disturbance.kind", "noise", "slave.disturbance.kind", "one of", "noise"),
    ("channel.reference", "future", "channel.reference", "one of", "future"),
    # wrong-length vectors
    ("master.q0", [1.0, 2.0, 3.0], "master.q0", "2 entries", [1.0, 2.0, 3.0]),
    ("slave.dq0", [0.0], "slave.dq0", "2 entries", [0.0]),
    ("trajectory.amplitude", [1.0, 1.0, 1.0], "trajectory.amplitude", "2 entries", None),
    # horizon and steps
    ("simulation.t_end", 1.0005, "simulation.t_end", "whole number of control periods", 1.0005),
    ("simulation.control_period", 0.003, "simulation.t_end", "whole number", 20.0),
    ("simulation.control_period", 30.0, "simulation.t_end", "", 20.0),
    ("simulation.substeps", 0, "simulation.substeps", "integer >= 1", 0),
    ("simulation.substeps", -2, "simulation.substeps", "integer >= 1", -2),
    ("simulation.substeps", 1.5, "simulation.substeps", "integer >= 1", 1.5),
    ("simulation.substeps", 2.0, "simulation.substeps", "integer >= 1", 2.0),
    ("simulation.log_every", 0, "simulation.log_every", "integer >= 1", 0),
    ("simulation.max_joint_speed", 0.0, "simulation.max_joint_speed", "> 0", 0.0),
    # payloads
    ("payload.0.time", -1.0, "payload[0].time", ">= 0", -1.0),
    ("payload.0.mass", -0.5, "payload[0].mass", "tip mass positive", -0.5),
    ("payload.0.mass", -1.0, "payload[0].mass", "tip mass positive", -1.0),
    (
        "payload",
        [{"arm": "slave", "mass": 0.1, "time": 1.0}, {"arm": "slave", "mass": -0.7, "time": 2.0}],
        "payload[1].mass",
        "tip mass positive",
        -0.7,
    ),
    (
        "payload",
        [{"arm": "master", "mass": -0.6, "time": 1.0}],
        "payload[0].mass",
        "tip mass positive",
        -0.6,
    ),
    # random mass uncertainty
    ("master.uncertainty", {"kind": "random", "bound": 1.0}, "master.uncertainty.bound", "", 1.0),
    ("master.uncertainty", {"kind": "random", "seed": -1}, "master.uncertainty.seed", ">= 0", -1),
    (
        "slave.uncertainty",
        {"kind": "random", "seed": 1.5},
        "slave.uncertainty.seed",
        "integer",
        1.5,
    ),
    (
        "slave.uncertainty",
        {"kind": "sinusoid", "amplitude": 1.2},
        "slave.uncertainty.amplitude",
        "",
        1.2,
    ),
]


@pytest.mark.parametrize(
    ("key", "value", "field", "requirement", "reported"),
    BAD,
    ids=[f"{b[0]}={b[1]!r}"[:60] for b in BAD],
)
def test_bad_input_names_field_requirement_and_value(key, value, field, requirement, reported):
    with pytest.raises(ParameterError) as info:
        load_scenario(ANF, {key: value})
    assert_names(info.value, field, reported, requirement)


@pytest.mark.parametrize("sid", IDS)
@pytest.mark.parametrize("bad", [math.nan, "1.0", True], ids=["nan", "str", "bool"])
def test_every_numeric_parameter_rejects_nan_strings_and_bools(sid, bad):
    """Sweep every numeric leaf of the built-in scenarios (vectors entry by entry)."""
    base = load_scenario(sid).to_dict()
    leaves = list(_numeric_leaves(base))
    assert len(leaves) > 40  # the sweep really covers the scenario
    missed = []
    for key, v in leaves:
        if key.startswith("trajectory.") and not isinstance(v, list):
            continue  # scalar trajectory fields: see test_scalar_trajectory_field_named_exactly
        if isinstance(v, list):
            value: Any = [bad, *v[1:]]
            expect = _field_of(key) + "[0]"
        else:
            value, expect = bad, _field_of(key)
        try:
            scenario_from_dict(apply_overrides(base, {key: value}))
        except ParameterError as err:
            if err.field != expect:
                missed.append(f"{key}: named {err.field!r}, expected {expect!r}")
            elif str(err) != f"{err.field}: {err.requirement}, got {err.value!r}":
                missed.append(f"{key}: message {err}")
        else:
            missed.append(f"{key}={value!r} accepted")
    assert not missed, "\n".join(missed)


@pytest.mark.parametrize("name", ["amplitude", "frequency", "phase", "offset"])
def test_scalar_trajectory_field_named_exactly(name):
    with pytest.raises(ParameterError) as info:
        load_scenario(ANF, {f"trajectory.{name}": math.nan})
    assert_names(info.value, f"trajectory.{name}", math.nan)


def _numeric_leaves(d: dict[str, Any], pre: str = ""):
    for k, v in d.items():
        key = f"{pre}.{k}" if pre else k
        if isinstance(v, dict):
            yield from _numeric_leaves(v, key)
        elif isinstance(v, list) and v and isinstance(v[0], dict):
            for i, entry in enumerate(v):
                yield from _numeric_leaves(entry, f"{key}.{i}")
        elif isinstance(v, list) or (isinstance(v, (int, float)) and not isinstance(v, bool)):
            yield key, v


def _field_of(key: str) -> str:
    """Dotted override path -> the field name errors use (``payload.0.x`` -> ``payload[0].x``)."""
    parts = key.split(".")
    out = parts[0]
    for p in parts[1:]:
        out += f"[{p}]" if p.isdigit() else f".{p}"
    return out


@pytest.mark.parametrize(
    ("table", "key", "field"),
    [
        ("master.model", "m1", "master.model.m1"),
        ("slave.controller", "alpha", "slave.controller.alpha"),
        ("slave.controller", "K", "slave.controller.K"),
        ("master.controller", "c_max", "master.controller.c_max"),
        ("channel.delay", "rate", "channel.delay.rate"),
        ("simulation", "t_end", "simulation.t_end"),
        ("simulation", "control_period", "simulation.control_period"),
        ("master.disturbance", "amplitude", "master.disturbance.amplitude"),
        ("slave.uncertainty", "amplitude", "slave.uncertainty.amplitude"),
        ("metrics", "settling_band", "metrics.settling_band"),
    ],
)
def test_toml_nan_rejected(tmp_path, table, key, field):
    path = tmp_path / "nan.toml"
    path.write_text(f"[{table}]\n{key} = nan\n")
    with pytest.raises(ParameterError) as info:
        load_scenario(path)
    assert_names(info.value, field, math.nan)


def test_toml_nan_in_vector_and_payload(tmp_path):
    path = tmp_path / "nan.toml"
    path.write_text("[master]\nq0 = [0.0, nan]\n")
    with pytest.raises(ParameterError) as info:
        load_scenario(path)
    assert_names(info.value, "master.q0[1]", math.nan, "finite")
    path.write_text("[[payload]]\narm = 'slave'\nmass = nan\ntime = 1.0\n")
    with pytest.raises(ParameterError) as info:
        load_scenario(path)
    assert_names(info.value, "payload[0].mass", math.nan, "finite")


def test_toml_inf_allowed_only_where_documented(tmp_path):
    path = tmp_path / "inf.toml"
    path.write_text("[slave.controller]\nkind = 'anftsmc'\nc_max = inf\n")
    assert load_scenario(path).slave.controller.c_max == math.inf  # projection off
    path.write_text("[slave.controller]\nkind = 'anftsmc'\nK = inf\n")
    with pytest.raises(ParameterError) as info:
        load_scenario(path)
    assert_names(info.value, "slave.controller.K", math.inf, "finite")
    path.write_text("[simulation]\nt_end = -inf\n")
    with pytest.raises(ParameterError) as info:
        load_scenario(path)
    assert_names(info.value, "simulation.t_end", -math.inf)


def test_invalid_toml_syntax_is_a_parameter_error(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text("[simulation\nt_end = 1\n")
    with pytest.raises(ParameterError) as info:
        load_scenario(path)
    assert info.value.field == str(path)
    assert "TOML" in info.value.requirement


def test_unknown_scenario_lists_builtin_ids(tmp_path):
    with pytest.raises(ParameterError) as info:
        load_scenario("paper-nonexistent-v9")
    assert info.value.field == "scenario"
    assert info.value.value == "paper-nonexistent-v9"
    for sid in IDS:
        assert sid in info.value.requirement
    with pytest.raises(ParameterError):
        load_scenario(tmp_path / "missing.toml")


def test_validation_happens_before_simulation():
    """A bad parameter never reaches the compiled loop: the error comes from load_scenario,
    and frozen dataclasses refuse bad values at construction too."""
    with pytest.raises(ParameterError) as info:
        NFTSMC(alpha=2.5)
    assert info.value.field == "alpha"
    with pytest.raises(ParameterError) as info:
        Scenario(payload=(teleopsim.uncertainty.Payload(mass=-0.5),))
    assert info.value.field == "payload[0].mass"
    with pytest.raises(ParameterError) as info:
        PiecewiseLinearDelay(times=(0.0, 1.0), values=(0.0, 1.0))
    assert ORDER in info.value.requirement


# ----------------------------------------------------------------------------- round trips
@pytest.mark.parametrize("sid", IDS)
def test_dict_round_trip(sid):
    sc = load_scenario(sid)
    assert sc.id == sid
    again = scenario_from_dict(sc.to_dict())
    assert again == sc
    assert again.to_dict() == sc.to_dict()


@pytest.mark.parametrize("sid", IDS)
def test_toml_text_round_trip(sid):
    sc = load_scenario(sid)
    text = sc.to_toml()
    again = scenario_from_dict(tomllib.loads(text))
    assert again == sc
    assert again.to_toml() == text


def test_round_trip_of_non_default_kinds(tmp_path):
    sc = load_scenario(
        NF,
        {
            "slave.controller.kind": "pd",
            "slave.controller.kp": 50.0,
            "master.uncertainty": {"kind": "random", "bound": 0.05, "seed": 7},
            "slave.uncertainty": {"kind": "constant", "value": -0.05},
            "channel.delay": {
                "kind": "piecewise_linear",
                "times": [0.0, 1.0, 3.0],
                "values": [0.2, 0.6, 0.4],
            },
            "channel.reference": "desired",
            "trajectory.amplitude": [1.0, 0.5],
            "payload": [
                {"arm": "slave", "mass": 0.1, "time": 5.0},
                {"arm": "master", "mass": 0.2, "time": 2.0},
            ],
            "simulation.substeps": 2,
            "simulation.integrator": "euler",
        },
    )
    assert scenario_from_dict(sc.to_dict()) == sc
    assert scenario_from_dict(tomllib.loads(sc.to_toml())) == sc
    path = tmp_path / "s.toml"
    path.write_text(sc.to_toml())
    assert load_scenario(path) == sc


def test_builtin_scenarios_listed():
    ids = teleopsim.builtin_scenarios()
    for sid in IDS:
        assert sid in ids
    assert ids == sorted(ids)


def test_builtin_scenarios_hold_the_paper_values():
    nf, anf = load_scenario(NF), load_scenario(ANF)
    assert isinstance(nf.master.controller, NFTSMC) and isinstance(nf.slave.controller, NFTSMC)
    assert isinstance(anf.master.controller, ANFTSMC)
    assert isinstance(anf.slave.controller, ANFTSMC)
    for sc in (nf, anf):
        assert sc.master.q0 == (0.6, 0.1) and sc.slave.q0 == (-4.0, -5.0)
        assert (sc.master.model.m1, sc.master.model.m2, sc.master.model.l1) == (4.0, 0.5, 0.5)
        assert sc.slave.controller.alpha == 1.5 and sc.slave.controller.beta == 2.0
        assert sc.payload[0].to_dict() == {"arm": "slave", "mass": 0.1, "time": 5.0}
    assert (nf.slave.controller.c0, nf.slave.controller.c1, nf.slave.controller.c2) == (
        9.5,
        2.2,
        2.8,
    )


# ----------------------------------------------------------------------------- overrides
def test_override_dotted_key():
    sc = load_scenario(ANF, {"slave.controller.K": 3.0})
    assert sc.slave.controller.K == 3.0
    assert sc.master.controller.K == load_scenario(ANF).master.controller.K
    assert sc.slave.controller.alpha == 1.5  # the rest of the table is kept


def test_override_double_underscore_form():
    sc = load_scenario(ANF, {"payload.0.time": 1.0}, simulation__t_end=2.0)
    assert sc.simulation.t_end == 2.0
    assert sc.simulation.n_control == 2000
    sc = load_scenario(ANF, slave__controller__K=4.0, master__q0=[0.1, 0.2])
    assert sc.slave.controller.K == 4.0
    assert sc.master.q0 == (0.1, 0.2)


def test_documented_short_horizon_example():
    # the docstring example of load_scenario: the built-in payload at 5 s is then never reached
    sc = load_scenario(ANF, simulation__t_end=2.0)
    assert sc.simulation.t_end == 2.0
    assert sc.payload[0].time == 5.0


def test_payload_after_t_end_is_allowed_and_never_fires():
    """scenario.py accepts a payload after t_end (so a run can be shortened); it never fires."""
    res = simulate(load_scenario(NF, {"simulation.t_end": 0.5, "payload.0.mass": 0.3}))
    assert res.status == "ok"
    m2 = res.mass[1, :, 1]
    np.testing.assert_allclose(m2, 0.5 * (1 + 0.1 * np.sin(res.t)), rtol=1e-12)  # no +0.3 kg
    # within the horizon it does fire
    res = simulate(load_scenario(NF, {**SHORT, "payload.0.mass": 0.3}))
    after = res.t >= 0.25
    np.testing.assert_allclose(
        res.mass[1, :, 1], 0.5 * (1 + 0.1 * np.sin(res.t)) + 0.3 * after, rtol=1e-12
    )


def test_switching_kind_resets_the_table():
    # the anftsmc keys (gamma_0, a, ...) of the old kind must not be errors for "pd"
    sc = load_scenario(ANF, {"slave.controller.kind": "pd"})
    assert sc.slave.controller == PDGravity()
    assert isinstance(sc.master.controller, ANFTSMC)
    # kind is applied first whatever the order of the overrides
    sc = load_scenario(ANF, {"slave.controller.kp": 50.0, "slave.controller.kind": "pd"})
    assert sc.slave.controller == PDGravity(kp=50.0)
    sc = load_scenario(ANF, slave__controller__kind="nftsmc", slave__controller__c0=3.0)
    assert sc.slave.controller == NFTSMC(c0=3.0)
    # setting the same kind keeps the other keys
    base = load_scenario(ANF, {"slave.controller.K": 3.0})
    assert base.replace(**{"slave.controller.kind": "anftsmc"}).slave.controller.K == 3.0
    # a delay kind switch drops the exponential's keys too
    sc = load_scenario(ANF, {"channel.delay.kind": "constant", "channel.delay.value": 0.2})
    assert sc.channel.delay.to_dict() == {"kind": "constant", "value": 0.2}


def test_list_index_paths():
    sc = load_scenario(ANF, {"payload.0.time": 2.5, "payload.0.mass": 0.3})
    assert sc.payload[0].time == 2.5 and sc.payload[0].mass == 0.3
    sc = load_scenario(ANF, {"master.q0.1": 0.7})
    assert sc.master.q0 == (0.6, 0.7)
    for key in ("payload.1.time", "payload.x.time", "master.q0.2"):
        with pytest.raises(ParameterError) as info:
            load_scenario(ANF, {key: 1.0})
        assert info.value.field == key


def test_bad_override_paths():
    with pytest.raises(ParameterError) as info:
        load_scenario(ANF, {"simulation.t_end.x": 1.0})
    assert info.value.field == "simulation.t_end.x"
    assert "not a table" in info.value.requirement
    for key in ("slave..K", ".x", "x."):
        with pytest.raises(ParameterError) as info:
            load_scenario(ANF, {key: 1.0})
        assert info.value.field == key


def test_apply_overrides_does_not_mutate_its_input():
    data = load_scenario(ANF).to_dict()
    before = tomli_w.dumps(data)
    out = apply_overrides(data, {"slave.controller.kind": "pd", "simulation.t_end": 10.0})
    assert tomli_w.dumps(data) == before
    assert out["slave"]["controller"] == {"kind": "pd"}
    assert out["simulation"]["t_end"] == 10.0


def test_scenario_replace():
    sc = load_scenario(ANF)
    k0 = sc.slave.controller.K
    assert k0 != 3.0
    new = sc.replace(**{"slave.controller.K": 3.0, "simulation.t_end": 10.0})
    assert new.slave.controller.K == 3.0 and new.simulation.t_end == 10.0
    assert new.master == sc.master
    assert sc.slave.controller.K == k0 and sc.simulation.t_end == 20.0  # original untouched
    assert new.replace(**{"slave.controller.K": k0, "simulation.t_end": 20.0}) == sc
    assert sc.replace() == sc
    with pytest.raises(ParameterError) as info:
        sc.replace(**{"slave.controller.alpha": 3.0})
    assert info.value.field == "slave.controller.alpha"


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("3", 3),
        ("1e-3", 1e-3),
        ("[1, 2]", [1, 2]),
        ("zoh", "zoh"),
        ("inf", math.inf),
        ('"x"', "x"),
        ("-2.5", -2.5),
        ("true", True),
        ("rk4", "rk4"),
        ("{ kind = 'constant', value = 0.2 }", {"kind": "constant", "value": 0.2}),
    ],
)
def test_parse_value(text, expected):
    got = parse_value(text)
    assert got == expected
    assert type(got) is type(expected)


def test_parse_value_nan_feeds_validation():
    assert math.isnan(parse_value("nan"))
    with pytest.raises(ParameterError) as info:
        load_scenario(ANF, {"slave.controller.K": parse_value("nan")})
    assert_names(info.value, "slave.controller.K", math.nan)


# ----------------------------------------------------------------------------- delay traces
def _write_trace(path: Path, rows: list[tuple[float, float]]) -> None:
    path.write_text("t,delay\n" + "".join(f"{t!r},{d!r}\n" for t, d in rows))


TRACE_SCENARIO = """\
id = "trace-test"
[simulation]
t_end = 1.0
[master.controller]
kind = "pd"
[slave.controller]
kind = "pd"
[channel.delay]
kind = "piecewise_linear"
file = "trace.csv"
"""


def test_piecewise_linear_delay_from_csv(tmp_path, monkeypatch):
    scen_dir = tmp_path / "scen"
    scen_dir.mkdir()
    rows = [(0.0, 0.1), (0.3, 0.3), (0.6, 0.2), (2.0, 0.25)]
    _write_trace(scen_dir / "trace.csv", rows)
    (scen_dir / "scenario.toml").write_text(TRACE_SCENARIO)
    other = tmp_path / "elsewhere"
    other.mkdir()
    monkeypatch.chdir(other)  # the file is relative to the scenario, not the cwd
    sc = load_scenario(scen_dir / "scenario.toml")
    d = sc.channel.delay
    assert isinstance(d, PiecewiseLinearDelay)
    assert d.times == tuple(r[0] for r in rows)
    assert d.values == tuple(r[1] for r in rows)
    # the saved scenario carries the trace itself, so it reloads without the CSV
    assert scenario_from_dict(tomllib.loads(sc.to_toml())) == sc
    res = simulate(sc)
    assert res.status == "ok"
    expected = np.interp(res.t, [r[0] for r in rows], [r[1] for r in rows])
    np.testing.assert_allclose(res.delay, expected, rtol=0, atol=1e-12)


def test_csv_trace_with_bad_slope_rejected(tmp_path):
    _write_trace(tmp_path / "trace.csv", [(0.0, 0.2), (1.0, 0.3), (2.0, 1.5)])  # slope 1.2
    (tmp_path / "scenario.toml").write_text(TRACE_SCENARIO)
    with pytest.raises(ParameterError) as info:
        load_scenario(tmp_path / "scenario.toml")
    err = info.value
    assert err.field.startswith("channel.delay")
    assert ORDER in err.requirement
    assert "slope" in err.requirement and "knots 1 and 2" in err.requirement
    assert err.value == pytest.approx(1.2)


def test_csv_trace_bad_slope_field_matches_inline_profile(tmp_path):
    _write_trace(tmp_path / "trace.csv", [(0.0, 0.2), (1.0, 0.3), (2.0, 1.5)])  # slope 1.2
    (tmp_path / "scenario.toml").write_text(TRACE_SCENARIO)
    with pytest.raises(ParameterError) as info:
        load_scenario(tmp_path / "scenario.toml")
    err = info.value
    assert_names(err, "channel.delay", requirement=ORDER)
    assert "slope" in err.requirement and "knots 1 and 2" in err.requirement
    assert err.value == pytest.approx(1.2)


@pytest.mark.parametrize(
    ("content", "field", "requirement"),
    [
        ("t,delay\n0,0.1\n1,-0.2\n", "channel.delay.values[1]", ">= 0"),
        ("t,delay\n0,0.1\n0,0.2\n", "channel.delay.times[1]", "increasing"),
        ("time,T\n0,0.1\n", "channel.delay.file", "'t' and 'delay'"),
        ("t,delay\n0,abc\n", "channel.delay.file", "numbers"),
        ("t,delay\n", "channel.delay.times", "at least one knot"),
    ],
)
def test_csv_trace_other_errors(tmp_path, content, field, requirement):
    (tmp_path / "trace.csv").write_text(content)
    (tmp_path / "scenario.toml").write_text(TRACE_SCENARIO)
    with pytest.raises(ParameterError) as info:
        load_scenario(tmp_path / "scenario.toml")
    assert_names(info.value, field, requirement=requirement)


def test_csv_trace_missing_file_or_extra_keys(tmp_path):
    (tmp_path / "scenario.toml").write_text(TRACE_SCENARIO)
    with pytest.raises(ParameterError) as info:
        load_scenario(tmp_path / "scenario.toml")
    assert_names(info.value, "channel.delay.file", requirement="existing CSV")
    assert info.value.value == str(tmp_path / "trace.csv")
    _write_trace(tmp_path / "trace.csv", [(0.0, 0.1), (1.0, 0.2)])
    (tmp_path / "scenario.toml").write_text(TRACE_SCENARIO + "times = [0.0]\n")
    with pytest.raises(ParameterError) as info:
        load_scenario(tmp_path / "scenario.toml")
    assert info.value.field == "channel.delay.times"


# ----------------------------------------------------------------------------- random masses
def _random(seed_m: int, seed_s: int, bound: float = 0.1) -> Scenario:
    return load_scenario(
        NF,
        {
            **SHORT,
            "master.uncertainty": {"kind": "random", "bound": bound, "seed": seed_m},
            "slave.uncertainty": {"kind": "random", "bound": bound, "seed": seed_s},
        },
    )


def test_random_masses_same_seed_bit_identical():
    a, b = simulate(_random(1, 1)), simulate(_random(1, 1))
    assert a.status == b.status == "ok"
    assert np.array_equal(a.q, b.q)
    assert np.array_equal(a.u, b.u)
    assert np.array_equal(a.mass, b.mass)


def test_random_masses_different_seeds_differ():
    a, c = simulate(_random(1, 1)), simulate(_random(2, 2))
    assert not np.array_equal(a.mass[:, 0], c.mass[:, 0])
    assert not np.array_equal(a.q, c.q)
    assert not np.array_equal(a.u, c.u)
    # changing only the slave's seed leaves the master's masses alone
    d = simulate(_random(1, 2))
    assert np.array_equal(a.mass[0], d.mass[0])
    assert not np.array_equal(a.mass[1, 0], d.mass[1, 0])


def test_random_masses_master_and_slave_draw_differently():
    sc = _random(5, 5)
    delta = pack(sc)["mass_pert"][:, :, 0]  # constant part of delta per arm and mass
    assert delta.shape == (2, 2)
    assert not np.array_equal(delta[0], delta[1])
    np.testing.assert_array_equal(delta[0], sc.master.uncertainty.draws(2, 0))
    np.testing.assert_array_equal(delta[1], sc.slave.uncertainty.draws(2, 1))
    res = simulate(sc)
    nominal = np.array([4.0, 0.5])
    # true masses before the payload (t < 0.25 s) are nominal * (1 + delta), held constant
    early = res.t < 0.25
    for arm in (0, 1):
        np.testing.assert_allclose(
            res.mass[arm, early], np.tile(nominal * (1 + delta[arm]), (early.sum(), 1))
        )


@pytest.mark.parametrize("bound", [0.0, 0.02, 0.1, 0.5])
def test_random_draws_within_bound(bound):
    draws = np.array(
        [RandomMassUncertainty(bound=bound, seed=s).draws(2, k) for s in range(200) for k in (0, 1)]
    )
    assert np.all(np.abs(draws) <= bound)
    if bound > 0:
        assert draws.min() < -0.8 * bound and draws.max() > 0.8 * bound  # fills the interval
        assert len(np.unique(draws)) == draws.size


def test_random_true_masses_within_bound():
    bound = 0.1
    res = simulate(_random(3, 4, bound=bound))
    rel = res.mass[:, res.t < 0.25] / np.array([4.0, 0.5]) - 1.0  # before the payload
    assert np.all(np.abs(rel) <= bound * (1 + 1e-12))
    assert np.all(rel != 0.0)


@pytest.mark.parametrize("kind", ["anftsmc", "nftsmc", "pd", "ctc", "smc"])
def test_paper_scenarios_take_every_gain_from_the_controller_defaults(kind):
    # the defaults are written once, in the controller classes: the files name only the kind
    sid = f"paper-{kind}-v1"
    raw = tomllib.loads((Path(teleopsim.__file__).parent / "scenarios" / f"{sid}.toml").read_text())
    sc = load_scenario(sid)
    for arm in ("master", "slave"):
        assert raw[arm]["controller"] == {"kind": kind}
        assert getattr(sc, arm).controller == CONTROLLERS[kind]()
