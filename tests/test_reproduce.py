"""``teleopsim reproduce``: figures, summary, claims computed from numbers, the HTML report."""

from __future__ import annotations

import dataclasses
import json
import re
import shlex
import shutil
from pathlib import Path

import numpy as np
import pytest

from teleopsim import cli, load_scenario
from teleopsim.reproduce.claims import Thresholds, best_lag, evaluate_claims
from teleopsim.reproduce.report import FIGURE_LIST
from teleopsim.reproduce.run import REMEDIED_ID, reproduce
from teleopsim.reproduce.study import STUDY_AXES, StudyAxis, _both, run_study

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "src" / "teleopsim" / "scenarios"
CRITERIA = ("settling", "tracking", "payload", "chattering")


@pytest.fixture(scope="module")
def report_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce")
    reproduce(out, study=False)
    return out


def test_every_figure_exists_in_png_and_pdf(report_dir):
    for stem, _caption in FIGURE_LIST:
        png = report_dir / "figures" / f"{stem}.png"
        pdf = report_dir / "figures" / f"{stem}.pdf"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", stem
        assert pdf.read_bytes()[:5] == b"%PDF-", stem
        assert png.stat().st_size > 10_000 and pdf.stat().st_size > 5_000, stem


def test_report_embeds_every_figure_and_is_self_contained(report_dir):
    html = (report_dir / "report.html").read_text()
    assert html.count('src="data:image/png;base64,') == len(FIGURE_LIST)
    for _stem, caption in FIGURE_LIST:
        assert caption.split(":")[0] in html
    # offline: no external resources
    assert "http://" not in html and "https://" not in html


def test_summary_agrees_with_a_fresh_run(report_dir, tmp_path):
    summary = json.loads((report_dir / "summary.json").read_text())
    for sid in ("paper-anftsmc-v1", "paper-nftsmc-v1", "paper-smc-v1"):
        out = tmp_path / sid
        assert cli.main(["run", sid, "--out", str(out), "--no-plots", "--quiet"]) == 0
        fresh = json.loads((out / "metrics.json").read_text())
        fresh.pop("wall_time_loop")
        assert summary["runs"][f"{sid}/zoh"] == fresh


def test_claim_verdicts_follow_the_numbers(report_dir):
    summary = json.loads((report_dir / "summary.json").read_text())
    meas = summary["measurements"]["zoh"]
    base = {c["id"]: c["holds"] for c in summary["claims"]["zoh"]}
    # the report's verdicts are what evaluate_claims gives on the stored numbers
    again = evaluate_claims(meas, Thresholds(), 20.0, 5.0)
    assert {c["id"]: c["holds"] for c in again} == base
    # measured ANFTSMC settling is ~3 s: "order of one second" fails at 2 s, holds at 5 s
    settle = max(meas["anftsmc"]["settling_master"], meas["anftsmc"]["settling_slave"])
    lo = dataclasses.replace(Thresholds(), one_second=settle - 0.01)
    hi = dataclasses.replace(Thresholds(), one_second=settle + 0.01)
    v_lo = {c["id"]: c["holds"] for c in evaluate_claims(meas, lo, 20.0, 5.0)}
    v_hi = {c["id"]: c["holds"] for c in evaluate_claims(meas, hi, 20.0, 5.0)}
    assert v_lo["anftsmc-one-second"] is False and v_hi["anftsmc-one-second"] is True
    # the master-slave mismatch (~0.88 rad) decides "delay does not affect the output"
    mm = meas["anftsmc"]["mismatch_late_rms"]
    v = {
        c["id"]: c["holds"]
        for c in evaluate_claims(
            meas, dataclasses.replace(Thresholds(), mismatch=mm * 1.01), 20.0, 5.0
        )
    }
    assert v["anftsmc-delay-no-effect"] is True and base["anftsmc-delay-no-effect"] is False


def _verdicts(rows):
    return {c["id"]: c["holds"] for c in rows}


def test_better_than_nftsmc_is_judged_on_each_criterion_for_both_laws(report_dir):
    summary = json.loads((report_dir / "summary.json").read_text())
    for key in ("claims", "claims_remedied"):
        for mode in ("zoh", "continuous"):
            ids = [c["id"] for c in summary[key][mode]]
            assert [f"anftsmc-better-{c}" for c in CRITERIA] == [
                i for i in ids if i.startswith("anftsmc-better-")
            ]
    meas = summary["measurements"]["zoh"]
    lit = _verdicts(summary["claims"]["zoh"])
    rem = _verdicts(summary["claims_remedied"]["zoh"])
    # the literal law settles the slave far sooner than NFTSMC but chatters more; the
    # remedied law's verdicts come from its own runs
    assert lit["anftsmc-better-settling"] is True and lit["anftsmc-better-chattering"] is False
    assert rem["anftsmc-better-chattering"] is True
    assert (
        meas["anftsmc_remedied"]["chattering_late_slave"]
        < meas["nftsmc"]["chattering_late_slave"]
        < meas["anftsmc"]["chattering_late_slave"]
    )
    # each verdict follows its own numbers: swapping the two laws flips every strict one
    swapped = _verdicts(
        evaluate_claims(
            {**meas, "nftsmc": meas["anftsmc"], "anftsmc": meas["nftsmc"]}, Thresholds(), 20.0, 5.0
        )
    )
    for c in ("settling", "chattering"):
        assert swapped[f"anftsmc-better-{c}"] is not lit[f"anftsmc-better-{c}"], c


def test_payload_reports_every_exit_and_recovery_is_the_last_entry(report_dir):
    summary = json.loads((report_dir / "summary.json").read_text())
    n = summary["measurements"]["zoh"]["nftsmc"]
    exits = n["payload_exits"]
    # NFTSMC's slave leaves the band twice after the payload (near 7.6-8.2 s and 13.9-14.5 s)
    assert len(exits) >= 2 and all(a >= n["payload_time"] for a, _ in exits)
    assert exits[0][1] < exits[1][0]
    assert n["payload_recovery"] == pytest.approx(exits[-1][1] - n["payload_time"])
    assert n["payload_recovery"] > 5.0  # beyond any 5 s window after the step
    row = {c["id"]: c for c in summary["claims"]["zoh"]}["nftsmc-payload"]
    for a, b in exits:
        assert f"{a:.2f}-{b:.2f}" in row["measured"]
    assert row["holds"] is False
    # an excursion still under way at the end: never recovered, whatever the peak
    meas = summary["measurements"]["zoh"]
    open_end = {**n, "payload_exits": [*exits, [19.5, None]], "payload_recovery": None}
    thr = dataclasses.replace(Thresholds(), payload_peak=1.0, payload_recovery=100.0)
    rows = {c["id"]: c for c in evaluate_claims({**meas, "nftsmc": open_end}, thr, 20.0, 5.0)}
    assert "19.50-end" in rows["nftsmc-payload"]["measured"]
    assert rows["nftsmc-payload"]["holds"] is False
    assert {c["id"]: c for c in evaluate_claims(meas, thr, 20.0, 5.0)}["nftsmc-payload"]["holds"]


def test_remedied_scenario_is_the_literal_one_plus_the_remedies():
    lit = load_scenario("paper-anftsmc-v1").to_dict()
    rem = load_scenario(REMEDIED_ID).to_dict()
    remedies = ("boundary_layer", "c_max", "dead_zone")
    for arm in ("master", "slave"):
        c = rem[arm]["controller"]
        assert c["boundary_layer"] > 0 and c["dead_zone"] > 0 and c["c_max"] != float("inf")
        for sc in (lit, rem):
            for k in remedies:
                sc[arm]["controller"].pop(k)
    for sc in (lit, rem):
        sc.pop("id")
        sc.pop("description")
    # the same gains, plant, channel and payload: only the remedies differ
    assert rem == lit


def test_remedy_study_axes_default_to_the_shipped_remedied_scenario():
    shipped = load_scenario(REMEDIED_ID)
    axes = {ax.name: ax for ax in STUDY_AXES if ax.bases == (REMEDIED_ID,)}
    assert sorted(axes) == ["boundary_layer", "c_max", "dead_zone"]
    for ax in axes.values():
        # the value marked "default" in the report is the one the scenario ships
        assert load_scenario(REMEDIED_ID, ax.overrides(ax.default)) == shipped, ax.name
        for v in ax.values:
            if v != ax.default:
                assert load_scenario(REMEDIED_ID, ax.overrides(v)) != shipped, (ax.name, v)


def test_report_has_both_law_columns_and_lists_the_choices_left_open(report_dir):
    html = (report_dir / "report.html").read_text()
    assert "literal law (paper-anftsmc-v1)" in html
    assert f"remedied law ({REMEDIED_ID})" in html
    choices = html[html.index("Choices the paper left open") :]
    choices = choices[: choices.index("</table>")]
    for item in (
        "0.1 sin t",
        "M11",
        "G1",
        "(26)",
        "M0",
        "q_m(0)",
        "sample time",
        "solver",
        "horizon",
        "Sec. III",
    ):
        assert item in choices, item


def test_docs_stand_on_their_own():
    docs = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
    for path in docs:
        text = path.read_text()
        assert "SPEC" not in text and "shared/" not in text, path.name
    model = (ROOT / "docs" / "model.md").read_text()
    heads = re.findall(r"^## (\d+)\. (.+)$", model, flags=re.M)
    assert [int(n) for n, _ in heads] == list(range(1, 9))
    assert [h.split()[0].rstrip(":,") for _, h in heads] == [
        "System",
        "Plant",
        "Uncertainty",
        "Channel",
        "Controllers",
        "Errata",
        "What",
        "Metrics",
    ]
    errata = model[model.index("## 6.") : model.index("## 7.")]
    for item in ("M11", "G1", "(9)", "(16)", "(26)", "<=", "`K`", "Sec. III"):
        assert item in errata, item
    for item in ("0.1 sin t", "q_m(0)", "sample time", "solver", "horizon"):
        assert item in model, item


def test_cli_prints_both_laws_verdicts(report_dir, tmp_path, monkeypatch, capsys):
    import teleopsim.reproduce.run as run

    summary = json.loads((report_dir / "summary.json").read_text())
    monkeypatch.setattr(run, "reproduce", lambda out, **kw: summary)
    assert cli.main(["reproduce", "--out", str(tmp_path), "--no-study"]) == 0
    out = capsys.readouterr().out
    held = sum(c["holds"] for c in summary["claims_remedied"]["zoh"])
    assert f"claims, remedied law (zoh): {held} of " in out
    row = next(ln for ln in out.splitlines() if ln.endswith("NFTSMC: chattering"))
    # literal column first, remedied second: the literal law chatters more than NFTSMC
    assert row.split()[:5] == ["does", "not", "hold", "holds", "ANFTSMC"]


def test_scenario_comments_name_only_existing_cli_options():
    parser = cli.build_parser()
    commands = [
        cmd
        for path in sorted(SCENARIOS.glob("*.toml"))
        for cmd in re.findall(r"`teleopsim ([^`]+)`", path.read_text())
    ]
    assert commands  # the comments do point to the command that reruns the study
    for cmd in commands:
        parser.parse_args(shlex.split(cmd))  # SystemExit on an unknown option


def test_mode_comparison_present(report_dir):
    summary = json.loads((report_dir / "summary.json").read_text())
    assert [c["id"] for c in summary["claims"]["zoh"]] == [
        c["id"] for c in summary["claims"]["continuous"]
    ]
    assert "paper-anftsmc-v1/continuous" in summary["runs"]
    assert f"{REMEDIED_ID}/continuous" in summary["runs"]


def test_summary_is_deterministic(report_dir, tmp_path):
    reproduce(tmp_path, study=False, figures=False)
    assert (tmp_path / "summary.json").read_bytes() == (report_dir / "summary.json").read_bytes()


def test_best_lag_recovers_a_known_shift():
    t = np.arange(0.0, 10.0, 1e-3)
    lead = np.stack([np.sin(t), np.cos(2 * t)], 1)
    follow = np.stack([np.sin(t - 0.73), np.cos(2 * (t - 0.73))], 1)
    assert best_lag(t, lead, follow, (5.0, 10.0)) == pytest.approx(0.73, abs=1e-3)


def test_study_rows_and_drift_remedy():
    axis = StudyAxis(
        "K",
        "K",
        ("paper-anftsmc-v1",),
        (1.0, 2.0),
        lambda v: {**_both("K", v), "simulation.t_end": 4.0},
        2.0,
    )
    st = run_study(
        [axis],
        drift_cases=[("literal", {}), ("projection", _both("c_max", 15.0))],
        drift_horizon=12.0,
    )
    rows = st["axes"]["K"]["rows"]
    assert [r["value"] for r in rows] == [1.0, 2.0] and all(r["status"] == "ok" for r in rows)
    lit, proj = st["drift"]["rows"]
    # the literal law drifts past the projection bound; projection holds it there
    assert lit["c0_final_slave"] > 15.0 and lit["c0_drift_slave"] > 0.05
    assert proj["c0_final_slave"] == pytest.approx(15.0)
    assert max(st["_traces"]["projection"]["c0_slave"]) <= 15.0
    assert proj["c0_drift_slave"] < lit["c0_drift_slave"] / 10


def _chromium() -> str | None:
    return shutil.which("chromium") or shutil.which("chromium-browser")


def test_report_renders_in_headless_chromium(report_dir, tmp_path):
    pw = pytest.importorskip("playwright.sync_api", reason="playwright is not installed")
    exe = _chromium()
    if exe is None:
        pytest.skip("Debian's chromium is not installed (.ci/run installs it with apt-get)")
    errors: list[str] = []
    with pw.sync_playwright() as p:
        browser = p.chromium.launch(
            executable_path=exe,
            args=[
                "--no-sandbox",
                "--disable-gpu",
                "--disable-background-networking",
                "--disable-component-update",
                "--disable-sync",
                "--no-first-run",
            ],
        )
        page = browser.new_page(viewport={"width": 1280, "height": 2000})
        page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.goto((report_dir / "report.html").resolve().as_uri())
        page.wait_for_load_state("load")
        n_img = page.eval_on_selector_all("img", "els => els.length")
        loaded = page.eval_on_selector_all(
            "img", "els => els.filter(e => e.complete && e.naturalWidth > 0).length"
        )
        rows = page.eval_on_selector_all("table.claims tbody tr", "els => els.length")
        shot = tmp_path / "report.png"
        page.screenshot(path=str(shot), full_page=False)
        browser.close()
    assert n_img == len(FIGURE_LIST) and loaded == n_img
    assert rows >= 8
    assert errors == []
    assert shot.stat().st_size > 20_000
    Path("/tmp/teleopsim-report-screenshot.png").write_bytes(shot.read_bytes())
