"""Malformed inputs: each ends with exit code 2 and one line naming the field, before any work.

Also the memory budget, ids that could escape the output folder, the sweep journal's recovery
from a damaged line, the lock of a sweep directory, and the messages of the Python API.
"""

from __future__ import annotations

import fcntl
import json
import os
import socket
import sys
import threading
import warnings
from collections.abc import Callable
from pathlib import Path

import pytest

from teleopsim import ParameterError, load_scenario, simulate
from teleopsim.cli import EXIT_ERROR, EXIT_INPUT, main
from teleopsim.sim.simulate import memory_budget, run_memory
from teleopsim.sweeps.runner import _pending, run_sweep
from teleopsim.sweeps.spec import SweepSpec, load_sweep
from teleopsim.sweeps.store import LOCK, read_journal

SC = "paper-nftsmc-v1"
SHORT = ["--set", "simulation.t_end=0.2"]

SWEEP = """
id = "tiny-v1"
base = "paper-nftsmc-v1"
seed = 3
runs = 4
[overrides]
"simulation.t_end" = 0.05
[[axes]]
key = "slave.model.m2"
dist = "uniform"
low = -0.1
high = 0.1
scale = "relative"
"""


def one_line(err: str) -> str:
    """stderr holds exactly one line, starting with ``error: ``, and no traceback."""
    assert "Traceback" not in err
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("error: ")
    return lines[0]


def _files(root: Path) -> set[Path]:
    return {p for p in root.rglob("*")}


# ----------------------------------------------------------------------------- the cases
def _sweep_file(tmp: Path, text: str = SWEEP, name: str = "s.toml") -> str:
    (tmp / name).write_text(text)
    return str(tmp / name)


def _deep(n: int) -> str:
    return "[" * n + "]" * n


def _banner_server() -> str:
    """A TCP service that is not Dask: it greets every client with an SSH banner."""
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(4)
    conns: list[socket.socket] = []

    def serve() -> None:
        while True:
            try:
                c, _ = srv.accept()
            except OSError:
                return
            c.sendall(b"SSH-2.0-OpenSSH_9.2p1 Debian-2\r\n" * 4)
            conns.append(c)

    threading.Thread(target=serve, daemon=True).start()
    return f"tcp://127.0.0.1:{srv.getsockname()[1]}"


def _damaged_sweep_dir(tmp: Path) -> Path:
    d = tmp / "done"
    d.mkdir()
    (d / "sweep.json").write_text('{"format": 1, "hash": "ab", "spec": {"id": ')
    return d


# each case: (name, argv builder from tmp_path, text the line must contain)
CASES: list[tuple[str, Callable[[Path], list[str]], str]] = [
    ("id-absolute", lambda t: ["run", SC, *SHORT, "--set", f"id={t}/outside"], "id: must be"),
    ("id-dotdot", lambda t: ["run", SC, *SHORT, "--set", "id=../../outside"], "id: must be"),
    ("id-dot", lambda t: ["run", SC, *SHORT, "--set", "id=."], "id: must be"),
    (
        "sweep-id-absolute",
        lambda t: ["sweep", _sweep_file(t, SWEEP.replace('"tiny-v1"', f'"{t}/outside"'))],
        "id: must be",
    ),
    (
        "tune-id-absolute",
        lambda t: [
            "tune",
            SC,
            "--set",
            f"id={t}/outside",
            "--params",
            "K=1:10",
            "--objective",
            "slave.late_rms",
        ],
        "id: must be",
    ),
    ("t_end-1e9", lambda t: ["run", SC, "--set", "simulation.t_end=1e9"], "memory budget"),
    (
        "tune-t_end-1e9",
        lambda t: [
            "tune",
            SC,
            "--set",
            "simulation.t_end=1e9",
            "--params",
            "K=1:10",
            "--objective",
            "slave.late_rms",
        ],
        "memory budget",
    ),
    ("t_end-1e5", lambda t: ["run", SC, "--set", "simulation.t_end=1e5"], "memory budget"),
    ("substeps-1e8", lambda t: ["run", SC, "--set", "simulation.substeps=100000000"], "budget"),
    (
        "substeps-1e20-int",
        lambda t: ["run", SC, "--set", "simulation.substeps=100000000000000000000"],
        "simulation: must fit the memory budget",
    ),
    ("substeps-1e20-float", lambda t: ["run", SC, "--set", "simulation.substeps=1e20"], "substeps"),
    (
        "control_period-1e-320",
        lambda t: ["run", SC, "--set", "simulation.control_period=1e-320"],
        "control_period: must leave a finite number",
    ),
    (
        "sweep-runs-1e12",
        lambda t: ["sweep", _sweep_file(t, SWEEP.replace("runs = 4", "runs = 1000000000000"))],
        "runs: must fit the memory budget",
    ),
    (
        "sweep-grid-1e6-by-1e6",
        lambda t: [
            "sweep",
            _sweep_file(
                t,
                SWEEP
                + '[[axes]]\nkey = "slave.controller.K"\nlinspace = [1.0, 2.0, 1000000]\n'
                + '[[axes]]\nkey = "slave.controller.alpha"\nlinspace = [1.1, 1.9, 1000000]\n',
            ),
            "--dry-run",
        ],
        # one axis alone (1e6 values) or the 1e12-run table, depending on the machine's memory
        ": must fit the memory budget",
    ),
    ("binary-scenario", lambda t: ["run", str(_binary(t))], "must be a UTF-8 text"),
    ("binary-sweep", lambda t: ["sweep", str(_binary(t))], "must be a UTF-8 text"),
    ("delay-csv-short-row", lambda t: ["run", str(_csv_scenario(t, "0,0.5\n1\n"))], "line 3"),
    ("delay-csv-text", lambda t: ["run", str(_csv_scenario(t, "0,0.5\n1,abc\n"))], "numbers"),
    ("out-is-a-file", lambda t: ["run", SC, *SHORT, "--out", str(_a_file(t))], "--out: must be"),
    (
        "out-in-a-file",
        lambda t: ["run", SC, *SHORT, "--out", str(_a_file(t) / "sub")],
        "--out: must be",
    ),
    ("out-read-only", lambda t: ["run", SC, *SHORT, "--out", str(_read_only(t))], "--out: must"),
    ("sweep-out-is-a-file", lambda t: ["sweep", _sweep_file(t), "--out", str(_a_file(t))], "--out"),
    (
        "tune-out-in-a-file",
        lambda t: [
            "tune",
            SC,
            "--params",
            "K=1:10",
            "--objective",
            "slave.late_rms",
            "--out",
            str(_a_file(t) / "sub"),
        ],
        "--out: must be a directory, not inside the file",
    ),
    (
        "tune-out-read-only",
        lambda t: [
            "tune",
            SC,
            "--params",
            "K=1:10",
            "--objective",
            "slave.late_rms",
            "--out",
            str(_read_only(t) / "sub"),
        ],
        "--out: must be a directory it can write to",
    ),
    (
        "report-out-is-a-file",
        lambda t: ["sweep-report", str(t), "--out", str(_a_file(t))],
        "--out: must be a directory",
    ),
    (
        "corrupt-sweep-json",
        lambda t: ["sweep", _sweep_file(t), "--out", str(_damaged_sweep_dir(t))],
        "sweep.json: must be the sweep.json",
    ),
    (
        "corrupt-sweep-json-report",
        lambda t: ["sweep-report", str(_damaged_sweep_dir(t))],
        "sweep.json: must be the sweep.json",
    ),
    ("deep-file", lambda t: ["run", str(_deep_file(t))], "must not nest"),
    ("deep-sweep-file", lambda t: ["sweep", str(_deep_file(t))], "must not nest"),
    ("deep-set", lambda t: ["run", SC, "--set", f"master.q0={_deep(100000)}"], "--set: must not"),
    (
        "deep-objective",
        lambda t: ["tune", SC, "--params", "K=1:10", "--objective=" + "-" * 100000 + "1"],
        "--objective: must not nest",
    ),
    (
        "deep-objective-parens",
        lambda t: ["tune", SC, "--params", "K=1:10", "--objective", _deep(5000).replace("[", "(")],
        "--objective",
    ),
    (
        "scheduler-not-dask",
        lambda t: ["sweep", _sweep_file(t), "--out", str(t / "o"), "--scheduler", _banner_server()],
        "--scheduler: must be the address of a Dask scheduler",
    ),
    (
        "log_every-longer-than-run",
        lambda t: ["run", SC, *SHORT, "--set", "simulation.log_every=1000"],
        "log_every: must be <= the 200 control periods",
    ),
    (
        "late_window-longer-than-run",
        lambda t: ["run", SC, *SHORT, "--set", "metrics.late_window=5"],
        "metrics.late_window: must be <= simulation.t_end",
    ),
    ("empty-scenario-file", lambda t: ["run", str(_empty(t))], "name a built-in id"),
    ("validate-empty-file", lambda t: ["validate", str(_empty(t))], "sets nothing"),
    ("workers-0", lambda t: ["sweep", _sweep_file(t), "--workers", "0"], "--workers"),
    ("tune-workers-0", lambda t: ["tune", SC, "--params", "K", "--workers", "0"], "--workers"),
    ("unknown-option", lambda t: ["run", SC, "--frobnicate"], "--frobnicate"),
]


def _binary(t: Path) -> Path:
    p = t / "binary.toml"
    p.write_bytes(bytes(range(256)) * 4)
    return p


def _csv_scenario(t: Path, rows: str) -> Path:
    (t / "trace.csv").write_text("t,delay\n" + rows)
    p = t / "sc.toml"
    p.write_text('id = "csv"\n[channel.delay]\nkind = "piecewise_linear"\nfile = "trace.csv"\n')
    return p


def _a_file(t: Path) -> Path:
    p = t / "a-file"
    p.write_text("x")
    return p


def _read_only(t: Path) -> Path:
    d = t / "ro"
    d.mkdir()
    d.chmod(0o500)
    if os.access(d, os.W_OK):  # root writes anywhere: a read-only system directory instead
        d = Path("/sys/teleopsim-out")
        try:
            d.mkdir()
        except OSError:
            return d
        d.rmdir()  # pragma: no cover - no read-only place to try
        pytest.skip("no read-only directory available")  # pragma: no cover
    return d


def _deep_file(t: Path) -> Path:
    p = t / "deep.toml"
    p.write_text(f"id = {_deep(100000)}\n")
    return p


def _empty(t: Path) -> Path:
    p = t / "empty.toml"
    p.write_text("# nothing yet\n")
    return p


@pytest.mark.parametrize(("argv", "needle"), [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_malformed_input_is_one_line_and_exit_2(argv, needle, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    args = argv(tmp_path)
    before = _files(tmp_path)
    with pytest.raises(SystemExit) as info:  # argparse exits; everything else returns
        raise SystemExit(main(args))
    assert info.value.code == EXIT_INPUT
    captured = capsys.readouterr()
    line = one_line(captured.err)
    assert needle in line, line
    assert len(line) < 700, line  # values are quoted in at most ~200 characters
    made = _files(tmp_path) - before
    assert not [p for p in made if p.name in ("timeseries.csv", "runs.jsonl", "results.csv")]
    assert not (tmp_path / "outside").exists()


def test_a_long_value_is_quoted_in_at_most_200_characters(capsys):
    q0 = "[" + ", ".join(["0.5"] * 200_000) + "]"
    assert main(["validate", SC, "--set", f"master.q0={q0}"]) == EXIT_INPUT
    line = one_line(capsys.readouterr().err)
    assert line.startswith("error: master.q0: must have 2 entries")
    assert "(1000000 characters)" in line and len(line) < 400
    err = ParameterError("x", "must be short", "y" * 10_000)
    assert len(str(err)) < 300 and err.value == "y" * 10_000  # the value itself is kept


# ----------------------------------------------------------------------------- ids and paths
@pytest.mark.parametrize("bad", ["/tmp/x", "../x", "a/b", ".", "..", ".hidden", "a\\b", "", "é"])
def test_an_id_must_be_a_plain_name(bad):
    with pytest.raises(ParameterError) as info:
        load_scenario(SC, {"id": bad})
    assert info.value.field == "id"


def test_run_without_out_writes_under_runs_of_the_current_directory(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["run", SC, *SHORT, "--set", "id=my.run_1-a", "--no-plots", "--quiet"]) == 0
    assert {p.relative_to(tmp_path).parts[:2] for p in _files(tmp_path)} == {
        ("runs",),
        ("runs", "my.run_1-a"),
    }


def test_a_sweep_id_that_is_a_path_writes_nothing(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    target = tmp_path / "elsewhere" / "x"
    f = _sweep_file(tmp_path, SWEEP.replace('"tiny-v1"', f'"{target}"'))
    assert main(["sweep", f]) == EXIT_INPUT
    assert "id: must be a plain name" in one_line(capsys.readouterr().err)
    assert _files(tmp_path) == {Path(f)}


# ----------------------------------------------------------------------------- memory budget
def test_run_memory_is_the_size_of_the_buffers_the_run_allocates():
    from teleopsim.sim.simulate import _buffers, pack

    for ov in ({}, {"simulation.log_every": 7, "simulation.substeps": 3}):
        sc = load_scenario(SC, {"simulation.t_end": 0.3, **ov})
        allocated = sum(a.nbytes for a in _buffers(pack(sc)).values())
        logs, history = run_memory(sc)
        assert allocated <= logs + history <= allocated + 1024


def test_the_budget_is_overridable_and_checked(monkeypatch):
    monkeypatch.setenv("TELEOPSIM_MEMORY_BUDGET", "1.5G")
    assert memory_budget()[0] == int(1.5 * 2**30)
    monkeypatch.setenv("TELEOPSIM_MEMORY_BUDGET", "lots")
    with pytest.raises(ParameterError) as info:
        memory_budget()
    assert info.value.field == "TELEOPSIM_MEMORY_BUDGET"
    monkeypatch.delenv("TELEOPSIM_MEMORY_BUDGET")
    total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    assert memory_budget()[0] == total // 2


def test_a_run_over_the_budget_is_refused_with_the_estimate_and_what_to_change(monkeypatch):
    monkeypatch.setenv("TELEOPSIM_MEMORY_BUDGET", "1M")
    sc = load_scenario(SC, {"simulation.t_end": 10.0})  # ~3 MiB of buffers
    with pytest.raises(ParameterError) as info:
        simulate(sc)
    msg = str(info.value)
    assert info.value.field == "simulation" and "1 MiB" in msg and "log_every" in msg
    from teleopsim.sim.batch import simulate_batch

    with pytest.raises(ParameterError, match="memory budget"):
        simulate_batch([sc])
    with pytest.raises(ParameterError, match=r"lower simulation\.substeps"):  # history dominates
        simulate(sc.replace(**{"simulation.substeps": 8, "simulation.log_every": 100}))


def test_a_huge_sweep_is_made_lazily(tmp_path, monkeypatch):
    monkeypatch.setenv("TELEOPSIM_MEMORY_BUDGET", "1000T")
    spec = load_sweep(_sweep_file(tmp_path), runs=10**10)

    def no(*a):
        raise AssertionError("all seeds computed")

    monkeypatch.setattr(SweepSpec, "seeds", no)
    gen = _pending(spec, {0: {}})
    first = [next(gen) for _ in range(3)]
    assert [r.index for r in first] == [1, 2, 3]
    small = load_sweep(_sweep_file(tmp_path), common_draws=False)
    monkeypatch.undo()
    assert [small.run(i).seed for i in range(4)] == small.seeds()


# ----------------------------------------------------------------------------- messages
def test_a_diverging_run_warns_nothing():
    sc = load_scenario(SC, {"simulation.t_end": 0.2, "slave.controller.K": 1e300})
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        res = simulate(sc)
        m = res.metrics
    assert res.status == "diverged" and m["status"] == "diverged"


def test_simulate_of_a_dict_says_to_load_a_scenario():
    with pytest.raises(TypeError, match="load_scenario"):
        simulate({"id": "x"})  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("module", "argv", "extra", "other"),
    [
        ("dask.distributed", ["sweep", "SWEEP", "--scheduler", "local"], "dask", "[io]"),
    ],
)
def test_a_missing_extra_names_the_one_that_provides_it(
    module, argv, extra, other, tmp_path, monkeypatch, capsys
):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setitem(sys.modules, module, None)  # import raises ImportError
    argv = [_sweep_file(tmp_path) if a == "SWEEP" else a for a in argv]
    assert main([*argv, "--out", str(tmp_path / "o")]) == EXIT_ERROR
    line = one_line(capsys.readouterr().err)
    assert f"teleopsim[{extra}]" in line and other not in line, line


# ----------------------------------------------------------------------------- sweeps
@pytest.fixture(scope="module")
def finished(tmp_path_factory) -> tuple[str, Path]:
    root = tmp_path_factory.mktemp("sweep")
    f = _sweep_file(root)
    out = root / "out"
    s = run_sweep(f, out, workers=1, progress=False, table_format="csv")
    assert s.ran == 4
    return f, out


def _copy(src: Path, dst: Path) -> Path:
    dst.mkdir()
    for name in ("sweep.json", "runs.jsonl"):
        (dst / name).write_bytes((src / name).read_bytes())
    return dst


def test_a_damaged_middle_line_reruns_only_its_run(finished, tmp_path):
    f, src = finished
    out = _copy(src, tmp_path / "out")
    lines = (out / "runs.jsonl").read_bytes().splitlines(keepends=True)
    bad = json.loads(lines[1])["run"]
    lines[1] = lines[1][: len(lines[1]) // 2] + b"\n"  # torn, but not at the end
    (out / "runs.jsonl").write_bytes(b"".join(lines))
    records, _ = read_journal(out / "runs.jsonl")
    assert sorted(records) == sorted({0, 1, 2, 3} - {bad})
    s = run_sweep(f, out, workers=1, progress=False, table_format="csv")
    assert s.done_before == 3 and s.ran == 1
    again = [json.loads(x) for x in (out / "runs.jsonl").read_bytes().splitlines()[4:]]
    assert [r["run"] for r in again] == [bad]
    assert (out / "results.csv").read_text() == (src / "results.csv").read_text()


def test_a_second_sweep_on_the_same_directory_refuses(finished, tmp_path, capsys):
    f, src = finished
    out = _copy(src, tmp_path / "busy")
    with (out / LOCK).open("w") as fh:  # another sweep holds the lock
        fh.write("4242\n")
        fh.flush()
        fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        before = (out / "runs.jsonl").read_bytes()
        assert main(["sweep", f, "--out", str(out)]) == EXIT_INPUT
        line = one_line(capsys.readouterr().err)
        assert line.startswith("error: --out: is in use by another running sweep (pid 4242")
        assert (out / "runs.jsonl").read_bytes() == before
        assert not (out / "sessions.jsonl").exists()
    s = run_sweep(f, out, workers=1, progress=False)  # free again: resumes, nothing missing
    assert s.done_before == 4 and s.ran == 0


def test_an_edited_sweep_json_is_refused(finished, tmp_path):
    f, src = finished
    out = _copy(src, tmp_path / "edited")
    doc = json.loads((out / "sweep.json").read_text())
    doc["spec"]["runs"] = 3
    (out / "sweep.json").write_text(json.dumps(doc))
    with pytest.raises(ParameterError, match="does not match its hash"):
        run_sweep(f, out, workers=1, progress=False)


def test_a_sweep_whose_runs_in_flight_do_not_fit_is_refused_before_any_run(
    tmp_path, monkeypatch, capsys
):
    # each process holds threads + chunk copies of a run's buffers (simulate_batch keeps the
    # chunk's trajectories): the sweep checks that count, not one copy per thread, so a
    # budget the chunks overrun is refused up front instead of every run failing inside
    monkeypatch.setenv("TELEOPSIM_MEMORY_BUDGET", "20M")
    text = SWEEP.replace('"simulation.t_end" = 0.05', '"simulation.t_end" = 20.0')
    out = tmp_path / "out"
    rc = main(["sweep", _sweep_file(tmp_path, text), "--executor", "batch", "--out", str(out)])
    assert rc == EXIT_INPUT
    assert "memory budget" in one_line(capsys.readouterr().err)
    assert not (out / "runs.jsonl").exists()


def test_an_axis_that_sets_the_run_size_is_checked_at_its_ends(tmp_path, capsys):
    # an axis over t_end: its longest value must fit too, before any run
    text = SWEEP.replace(
        'key = "slave.model.m2"\ndist = "uniform"\nlow = -0.1\nhigh = 0.1\nscale = "relative"',
        'key = "simulation.t_end"\nvalues = [1.0, 1e5]',
    )
    out = tmp_path / "out"
    rc = main(["sweep", _sweep_file(tmp_path, text), "--out", str(out)])
    assert rc == EXIT_INPUT
    assert "memory budget" in one_line(capsys.readouterr().err)
    assert not (out / "runs.jsonl").exists()


def test_a_huge_linspace_is_refused_before_its_values_are_made(tmp_path, capsys):
    # 1e12 values would be 7.28 TiB of floats before any table check
    text = SWEEP.replace(
        'dist = "uniform"\nlow = -0.1\nhigh = 0.1\nscale = "relative"',
        "linspace = [0.4, 0.6, 1000000000000]",
    )
    rc = main(["sweep", _sweep_file(tmp_path, text), "--out", str(tmp_path / "out")])
    assert rc == EXIT_INPUT
    line = one_line(capsys.readouterr().err)
    assert "axes[0].linspace[2]" in line and "memory budget" in line


def test_a_sweep_without_an_id_names_the_file_name_it_fell_back_to(tmp_path, capsys):
    path = _sweep_file(tmp_path, SWEEP.replace('id = "tiny-v1"\n', ""), name="my sweep.toml")
    assert main(["sweep", path, "--out", str(tmp_path / "out")]) == EXIT_INPUT
    line = one_line(capsys.readouterr().err)
    assert "taken from the file name 'my sweep'" in line
