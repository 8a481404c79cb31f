"""``ris-uav reproduce`` and ``sca-scaling``: a tiny run writes every output with its provenance."""

import argparse
import csv
import json
from pathlib import Path

import pytest

from agents import reproduce
from agents.cli import COMMANDS
from baselines import scaling


def _args(module, argv: list[str]) -> argparse.Namespace:  # type: ignore[no-untyped-def]
    parser = argparse.ArgumentParser()
    module.configure(parser)
    return parser.parse_args(argv)


def test_registered_commands() -> None:
    assert COMMANDS["reproduce"][0] == "agents.reproduce"
    assert COMMANDS["sca-scaling"][0] == "baselines.scaling"


def test_reproduce_writes_figures_tables_and_provenance(tmp_path: Path) -> None:
    args = _args(
        reproduce, ["--draws", "2", "--T", "60", "100", "--jobs", "2", "--out", str(tmp_path), "--no-progress"]
    )
    assert reproduce.run(args) == 0
    for name in ("fig2.png", "fig3.png", "fig3.csv", "fig3.json", "reproduce.md"):
        assert (tmp_path / name).stat().st_size > 0
    rows = list(csv.DictReader((tmp_path / "fig3.csv").open()))
    curves = {"JT&PB", "T/NPB", "HT/PB", "HT/NPB", "upper bound", "T/NPB (phase mean)", "HT/NPB (phase mean)"}
    assert len(rows) == 2 * len(curves)
    assert {row["curve"] for row in rows} == curves
    doc = json.loads((tmp_path / "fig3.json").read_text())
    assert len(doc["draws"]) == 4
    assert doc["checks"]["bound_holds"] is True
    assert doc["checks"]["min_sca_over_bound"] >= 0.998
    assert doc["meta"]["command"].startswith("ris-uav reproduce --draws 2 --T 60 100")
    for record in doc["draws"]:
        assert max(record[name] for name in curves - {"upper bound"}) <= record["upper bound"]
    md = (tmp_path / "reproduce.md").read_text()
    assert "| T (s) | JT&PB | T/NPB | HT/PB | HT/NPB |" in md
    assert "Command: `ris-uav reproduce" in md and "Machine:" in md


def test_reproduce_rejects_bad_options(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="draws"):
        reproduce.run(_args(reproduce, ["--draws", "1", "--out", str(tmp_path)]))
    with pytest.raises(ValueError, match="jobs"):
        reproduce.run(_args(reproduce, ["--draws", "2", "--jobs", "0", "--out", str(tmp_path)]))


def test_scaling_writes_its_table(tmp_path: Path) -> None:
    args = _args(scaling, ["--draws", "1", "--N", "60", "100", "--form-N", "60", "--out", str(tmp_path)])
    assert scaling.run(args) == 0
    doc = json.loads((tmp_path / "sca_scaling.json").read_text())
    assert [row["N"] for row in doc["scaling"]] == [60, 100]
    assert len(doc["forms"]) == 4
    assert "wall_time" in doc["exponents"]
    assert "Command: `ris-uav sca-scaling" in (tmp_path / "sca_scaling.md").read_text()


def test_fig3_bands_are_bootstrap_cis_that_stay_above_zero(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """On a few draws far apart (a quick run), mean -+ the t half-width reaches below 0 bps/Hz; Fig. 3's
    bands are percentile-bootstrap CIs of the mean instead, within the draws' range, so never below 0."""
    import matplotlib.axes

    from baselines import reproduce as fig

    names = (*fig.METHODS, fig.BOUND, *(m + fig.PHASE_MEAN for m in fig.NPB_METHODS))
    records = [{"T": 60, **dict.fromkeys(names, rate)} for rate in (0.02, 3.0)]
    summary = fig._summary(records, [60])
    assert summary[60]["HT/NPB"]["mean"] - summary[60]["HT/NPB"]["ci95"] < 0  # the t interval would go below 0
    bands = []
    monkeypatch.setattr(matplotlib.axes.Axes, "fill_between", lambda ax, x, low, high, **kw: bands.append((low, high)))
    fig._fig3(tmp_path, summary, K=2)
    assert len(bands) == len(fig.METHODS)
    for low, high in bands:
        assert 0.02 <= low[0] <= high[0] <= 3.0
