"""``teleopsim reproduce`` keeps reporting progress while it draws the figures."""

from __future__ import annotations

import os
from pathlib import Path

from teleopsim.reproduce import run


def test_each_new_figure_is_reported_once(tmp_path):
    figdir = tmp_path / "figures"
    figdir.mkdir()
    (figdir / "old.pdf").write_bytes(b"%PDF earlier run")
    (figdir / "redrawn.pdf").write_bytes(b"%PDF earlier run")
    os.utime(figdir / "redrawn.pdf", ns=(1, 1))
    messages: list[str] = []
    with run._figure_progress(figdir, messages.append, every=0.001):
        for stem in ("fig02", "redrawn", "fig03"):
            (figdir / f"{stem}.png").write_bytes(b"png")
            with (figdir / f"{stem}.pdf").open("wb") as fh:  # written in parts
                fh.write(b"%PDF part 1")
                fh.flush()
                fh.write(b" part 2")
    # each new or redrawn figure once, numbered in the order seen; the untouched one not
    assert [m.split(": ")[0] for m in messages] == ["figure 1", "figure 2", "figure 3"]
    assert sorted(m.split(": ")[1] for m in messages) == ["fig02", "fig03", "redrawn"]

def test_reproduce_reports_figures_while_drawing(tmp_path, monkeypatch):
    def fake_report(out: Path, *args: object) -> Path:
        (out / "figures").mkdir(parents=True, exist_ok=True)
        for stem in ("fig02_mass_uncertainty", "nftsmc_errors"):
            (out / "figures" / f"{stem}.pdf").write_bytes(b"%PDF")
        return out / "report.html"

    monkeypatch.setattr(run, "run_paper", lambda thr, progress: ({"claims": {}}, {}))
    import teleopsim.reproduce.report as report

    monkeypatch.setattr(report, "write_report", fake_report)
    messages: list[str] = []
    run.reproduce(tmp_path, study=False, progress=messages.append)
    assert messages[0].startswith("figures (")
    assert messages[1:] == ["figure 1: fig02_mass_uncertainty", "figure 2: nftsmc_errors"]
