"""The CSV writer: every value is Python's ``repr`` of the float, so the file reads back bit
for bit, and the Arrow-formatted file (with pyarrow) is byte-identical to the pure-Python one."""

from __future__ import annotations

import csv
import math
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from teleopsim import io, load_scenario, simulate

EDGES = [
    0.0,
    -0.0,
    1.0,
    -4.0,
    20.0,
    0.1,
    -0.5,
    1 / 3,
    2 / 3,
    1e-4,
    -1e-4,
    9.99e-5,
    0.00012345,
    1e-5,
    1.5e-7,
    6.123233995736766e-17,
    5e-324,
    2.2250738585072014e-308,
    1234567890.5,
    1e10 + 0.5,
    12345678901234.5,
    123456789012345.6,
    999999999999999.9,
    1e15,
    9999999999999998.0,
    1e16,
    1.2345e16,
    2.5e20,
    1e22,
    1.7976931348623157e308,
    -1.7976931348623157e308,
    math.nan,
    math.inf,
    -math.inf,
]


def _python_only(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(io, "_pyarrow", lambda: None)


def _write_both(tmp_path: Path, cols: dict[str, np.ndarray], monkeypatch) -> tuple[bytes, bytes]:
    """The file from the writer as installed (Arrow if pyarrow is), and the pure-Python one."""
    io.write_csv(tmp_path / "fast.csv", cols)
    with monkeypatch.context() as m:
        _python_only(m)
        io.write_csv(tmp_path / "python.csv", cols)
    return (tmp_path / "fast.csv").read_bytes(), (tmp_path / "python.csv").read_bytes()


def _parse(data: bytes) -> tuple[list[str], np.ndarray]:
    rows = list(csv.reader(data.decode().splitlines()))
    return rows[0], np.array([[float(x) for x in r] for r in rows[1:]], dtype=float)


def _same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    """Equal bit for bit, except that every NaN is the NaN ``float("nan")`` reads back."""
    a, b = a.copy(), b.copy()
    a[np.isnan(a)] = math.nan
    b[np.isnan(b)] = math.nan
    return a.shape == b.shape and np.array_equal(a.view(np.uint64), b.view(np.uint64))


def test_python_writer_is_repr_of_every_value(tmp_path, monkeypatch):
    _python_only(monkeypatch)
    x = np.array(EDGES)
    io.write_csv(tmp_path / "a.csv", {"x": x, "y": x[::-1]})
    lines = (tmp_path / "a.csv").read_text().splitlines()
    assert lines[0] == "x,y"
    assert lines[1:] == [f"{a!r},{b!r}" for a, b in zip(EDGES, EDGES[::-1], strict=True)]


def test_fast_writer_is_byte_identical_and_exact_on_edge_values(tmp_path, monkeypatch):
    pytest.importorskip("pyarrow")
    rng = np.random.default_rng(7)
    n = 30_000
    cols = {
        "edges": np.resize(np.array(EDGES), n),
        "bits": rng.integers(0, 2**64, n, dtype=np.uint64).view(np.float64),  # every exponent
        "scaled": rng.standard_normal(n) * 10.0 ** rng.integers(-8, 18, n),
        "decimals": rng.integers(1, 10**6, n) / 10.0 ** rng.integers(0, 12, n),
        "ints": rng.integers(-(10**6), 10**6, n).astype(float),
        "ulps": np.nextafter(10.0 ** rng.integers(-6, 17, n), rng.choice([-np.inf, np.inf], n)),
    }
    monkeypatch.setattr(io, "_CHUNK_ROWS", 4096)  # several chunks, the last one partial
    fast, python = _write_both(tmp_path, cols, monkeypatch)
    assert fast == python
    header, data = _parse(fast)
    assert header == list(cols)
    assert _same_bits(data, np.column_stack(list(cols.values())))
    # io.read_csv (NumPy's parser) reads the same bits
    back = io.read_csv(tmp_path / "fast.csv")
    assert all(_same_bits(back[k], v) for k, v in cols.items())


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(width=64), min_size=1, max_size=50))
def test_fast_writer_matches_python_writer(tmp_path_factory, values):
    pytest.importorskip("pyarrow")
    x = np.array(values, dtype=float)
    tmp = tmp_path_factory.mktemp("csv")
    with pytest.MonkeyPatch.context() as mp:
        fast, python = _write_both(tmp, {"a": x, "b": -x}, mp)
    assert fast == python
    assert _same_bits(_parse(fast)[1], np.column_stack([x, -x]))


def test_run_columns_written_both_ways(tmp_path, monkeypatch):
    res = simulate(load_scenario("paper-anftsmc-v1", {"simulation.t_end": 0.5}))
    cols = res.columns()
    fast, python = _write_both(tmp_path, cols, monkeypatch)
    assert fast == python
    header, data = _parse(fast)
    assert header == list(cols)
    assert _same_bits(data, np.column_stack(list(cols.values())))


def test_empty_and_ragged_columns(tmp_path):
    io.write_csv(tmp_path / "e.csv", {"t": np.array([]), "q": np.array([])})
    assert (tmp_path / "e.csv").read_text() == "t,q\n"
    with pytest.raises(ValueError, match="same length"):
        io.write_csv(tmp_path / "r.csv", {"t": np.zeros(3), "q": np.zeros(2)})


def test_fast_writer_does_not_import_pandas(tmp_path):
    # pa.array() and Array.to_numpy() import pandas when it is installed (~0.2 s): the writer
    # must go through buffers only
    pytest.importorskip("pyarrow")
    import subprocess
    import sys

    code = (
        "import sys, numpy as np; from teleopsim import io; "
        f"io.write_csv({str(tmp_path / 'x.csv')!r}, {{'a': np.array([0.0, 1e-7, 0.5])}}); "
        "assert io._pyarrow() is not None; "
        "print(sorted(m for m in sys.modules if m.split('.')[0] == 'pandas'))"
    )
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip() == "[]"
    assert (tmp_path / "x.csv").read_text() == "a\n0.0\n1e-07\n0.5\n"


# --------------------------------------------------------------------- NetCDF and extras
@pytest.fixture(scope="module")
def mixed_run():
    """Master under PD (no estimates, s in rad/s), slave under ANFTSMC."""
    overrides = {"simulation.t_end": 0.3, "master.controller.kind": "pd"}
    return simulate(load_scenario("paper-anftsmc-v1", overrides))


@pytest.mark.parametrize("engine", ["h5netcdf", "scipy"])
def test_netcdf_has_arm_and_joint_dimensions_and_cf_attributes(
    mixed_run, tmp_path, monkeypatch, engine
):
    xr = pytest.importorskip("xarray")
    if engine == "scipy":
        monkeypatch.setitem(sys.modules, "h5netcdf", None)  # NetCDF3 through SciPy
    else:
        pytest.importorskip("h5netcdf")
    res = mixed_run
    res.to_netcdf(tmp_path / "r.nc")
    with xr.open_dataset(tmp_path / "r.nc") as ds:
        slave = ds.q.sel(arm="slave")
        assert slave.dims == ("t", "joint")
        np.testing.assert_array_equal(slave.values, res.q[1])
        np.testing.assert_array_equal(ds.u.sel(arm="master", joint=2).values, res.u[0, :, 1])
        np.testing.assert_array_equal(ds.qr.sel(arm="slave").values, res.qr[1])
        np.testing.assert_array_equal(ds.mass.sel(arm="slave").values, res.mass[1])
        assert list(ds.joint.values) == [1, 2]
        assert list(ds.mass_name.values) == ["m1", "m2"]
        assert ds.attrs["Conventions"].startswith("CF-")
        for name, var in ds.variables.items():
            assert var.attrs.get("long_name"), name
            if var.dtype.kind in "fiu":
                assert "units" in var.attrs, name
        units = {k: ds[k].attrs["units"] for k in ("t", "delay", "q", "dq", "u", "mass")}
        assert units == {
            "t": "s",
            "delay": "s",
            "q": "rad",
            "dq": "rad s-1",
            "u": "N m",
            "mass": "kg",
        }
        # estimates of the adaptive slave; NaN for the PD master, which has none
        np.testing.assert_array_equal(ds.c0_hat.sel(arm="slave").values, res.chat[1, :, 0])
        assert np.isnan(ds.c2_hat.sel(arm="master").values).all()
        assert ds.c0_hat.attrs["units"] == "rad s-2"
        # s of the PD master is e2 + kp/kd e1 (rad/s), the slave's surface (6) is in rad
        assert (ds.s.attrs["units_master"], ds.s.attrs["units_slave"]) == ("rad s-1", "rad")


def test_missing_extras_name_the_extra(mixed_run, monkeypatch):
    from teleopsim import simulate_batch

    batch = simulate_batch([mixed_run.scenario])
    monkeypatch.setitem(sys.modules, "pandas", None)
    monkeypatch.setitem(sys.modules, "xarray", None)
    for call, module in (
        (mixed_run.to_dataframe, "pandas"),
        (batch.to_dataframe, "pandas"),
        (mixed_run.to_dataset, "xarray"),
    ):
        with pytest.raises(ModuleNotFoundError) as info:
            call()
        msg = str(info.value)
        assert msg.startswith("to_data")
        assert f"needs {module}, from the 'io' extra (pip install 'teleopsim[io]')" in msg
        assert info.value.name == module
