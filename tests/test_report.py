"""The report command: figures and report.md from a tiny evaluation, and the book-table mode."""

import json

import numpy as np
import pytest

from agents import cli
from agents import report as rp
from agents.runio import read_csv


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    out = tmp_path_factory.mktemp("tiny")
    rc = cli.main(["eval", "--policies", "st-smc", "ismc", "--seeds", "2", "--episode-s", "0.4", "--out", str(out),
                   "--no-progress", "--n-boot", "100"])
    assert rc == 0
    return out


def test_eval_command_writes_its_files(tiny):
    for name in ("episodes.csv", "summary.md", "summary.csv", "config.json"):
        assert (tiny / name).exists(), name
    rows = read_csv(tiny / "episodes.csv")
    assert [(r["policy"], r["seed"]) for r in rows] == [("st-smc", "10000"), ("st-smc", "10001"),
                                                        ("ismc", "10000"), ("ismc", "10001")]
    assert json.loads((tiny / "config.json").read_text())["seeds"] == [10000, 10001]
    assert len(list((tiny / "episodes").rglob("*.npz"))) == 4


def test_report_command_produces_its_files(tiny, tmp_path):
    assert cli.main(["report", str(tiny), "--out", str(tmp_path)]) == 0
    text = (tmp_path / "report.md").read_text()
    for fig in ("comparison.png", "rmse_box.png", "st-smc.png", "ismc.png"):
        f = tmp_path / "figures" / fig
        assert f.exists() and f.stat().st_size > 5_000, fig
        assert f"figures/{fig}" in text
    assert "Paired differences" in text and "IQM" in text


def test_report_of_a_folder_without_logs_still_writes(tmp_path):
    out = tmp_path / "nolog"
    cli.main(["eval", "--policies", "st-smc", "--seeds", "2", "--episode-s", "0.1", "--out", str(out),
              "--no-progress", "--no-logs", "--n-boot", "50"])
    path = rp.report(out)
    assert "No saved log" in path.read_text()
    assert (out / "figures" / "rmse_box.png").exists()
    with pytest.raises(FileNotFoundError, match="quav eval"):
        rp.report(tmp_path)


def test_book_tables_are_complete_and_cited():
    assert rp.book_table_keys(["8.3"]) == ["8.3/1", "8.3/2", "8.3/3"]
    assert rp.book_table_keys(None) == ["3.2", "6.1", "6.2", "8.3/1", "8.3/2", "8.3/3"]
    with pytest.raises(ValueError, match="unknown book table"):
        rp.book_table_keys(["9.9"])
    import baselines
    from quav_gym import scenarios

    for tab in rp.BOOK_TABLES.values():
        assert tab.scenario in scenarios.names()
        assert set(tab.values) <= set(baselines.names())
        assert all(len(v) == 6 for v in tab.values.values())
        assert "docs/conventions.md#book-tables" in tab.source and tab.metric in ("iae", "ise")
    # a few values checked against the book's tables
    assert rp.BOOK_TABLES["3.2"].values["mstftsmc"][2] == 9.58
    assert rp.BOOK_TABLES["3.2"].att_ref_key == "euler_ref_raw"  # docs/conventions.md#attitude-reference-of-the-metrics
    assert rp.BOOK_TABLES["6.1"].values["ranftsmc"][1] == 1.322e-05
    assert rp.BOOK_TABLES["6.2"].values["ib-smc"][5] == 8.969
    assert rp.BOOK_TABLES["8.3/3"].values["fo-st-pid-smc"][3] == 0.8718
    assert rp.rel_diff(1.1, 1.0) == pytest.approx(0.1) and np.isnan(rp.rel_diff(1.0, 0.0))


def test_book_mode_on_a_shortened_run(tmp_path):
    assert cli.main(["report", "--book", "--tables", "3.2", "--episode-s", "0.05", "--out", str(tmp_path),
                     "--no-progress"]) == 0
    text = (tmp_path / "book.md").read_text()
    assert "NOT comparable" in text and "Table 3.2" in text and "| z | ST-SMC | 11.09 |" in text
    data = json.loads((tmp_path / "book.json").read_text())["3.2"]
    ours = data["ours"]["mstftsmc"]
    # recomputed from the saved log: IAE of z over the 50 steps of 1 ms
    from agents.runio import load_log, log_path

    log, _ = load_log(log_path(tmp_path / "table_3.2", "mstftsmc", 10_000))
    n = log["steps"]
    ez = np.abs(log["pos"][:n, 2] - log["ref_pos"][:n, 2])
    assert ours["euler_ref_raw"][2] == pytest.approx(np.sum(ez) * 0.001, rel=1e-9)
    assert ours["euler_ref"][2] == ours["euler_ref_raw"][2]  # position rows do not depend on the reference
