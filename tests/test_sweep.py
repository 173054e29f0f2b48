"""Robustness sweep on a tiny grid."""

import json

import numpy as np
import pytest

from agents import cli
from agents import sweep as sw
from agents.evaluate import EvalConfig
from agents.runio import load_log, read_csv

GRID = sw.SweepGrid(wind=(0.0, 12.0), turbulence=("none", "severe"), mass=(1.5,))


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep")
    res = sw.sweep(["st-smc", "b-smc"], GRID, EvalConfig(seeds=2, env_kwargs={"episode_s": 1.0}, out=out,
                                                                 progress=False, n_boot=100, save_logs=True))
    return res, out


def test_cells_cover_the_axes_and_flag_out_of_distribution():
    cells = sw.SweepGrid().cells()
    assert [c["value"] for c in cells if c["axis"] == "wind"] == [0.0, 2.0, 4.0, 6.0, 8.0, 10.0, 12.0]
    assert [c["value"] for c in cells if c["axis"] == "turbulence"] == ["none", "mil", "light", "moderate", "severe"]
    turb = {c["value"]: c["in_dist"] for c in cells if c["axis"] == "turbulence"}
    assert turb == {"none": False, "mil": True, "light": False, "moderate": False, "severe": False}
    mass = {c["value"]: c for c in cells if c["axis"] == "mass"}
    assert mass[1.5]["options"]["plant_factors"] == {"m": 1.5, "ixx": 1.5, "iyy": 1.5, "izz": 1.5}
    assert not mass[1.5]["in_dist"] and mass[1.2]["in_dist"] and not mass[0.6]["in_dist"]
    wind = {c["value"]: c["in_dist"] for c in cells if c["axis"] == "wind"}
    assert wind == {0.0: False, 2.0: False, 4.0: True, 6.0: True, 8.0: False, 10.0: False, 12.0: False}


def test_sweep_produces_its_table(tiny):
    res, out = tiny
    assert len(res.rows) == 5 * 2 * 2  # cells x policies x seeds
    for name in ("sweep.md", "sweep.csv", "sweep_summary.csv", "sweep.png", "config.json"):
        assert (out / name).exists(), name
    md = (out / "sweep.md").read_text()
    assert "## mean wind speed [m/s]" in md and "| 12.0 | ood |" in md and "| severe | ood |" in md
    assert "| st-smc | b-smc |" in md
    rows = read_csv(out / "sweep.csv")
    assert len(rows) == 20 and {"axis", "value", "in_dist", "rmse_3d", "crashed"} <= set(rows[0])
    assert json.loads((out / "config.json").read_text())["env_kwargs"]["randomize"] is False


def test_sweep_overrides_reach_the_episode(tiny):
    res, out = tiny
    calm = [r["rmse_3d"] for r in res.rows if r["axis"] == "wind" and r["value"] == 0.0 and r["policy"] == "st-smc"]
    gale = [r["rmse_3d"] for r in res.rows if r["axis"] == "wind" and r["value"] == 12.0 and r["policy"] == "st-smc"]
    assert np.mean(gale) > 2 * np.mean(calm)
    logs = sorted((out / "episodes" / "st-smc").glob("axis-mass_value-1.5_seed*.npz"))
    assert len(logs) == 2
    log, meta = load_log(logs[0])
    assert meta["options"]["plant_factors"]["m"] == 1.5
    assert log["params"]["m"] == pytest.approx(1.5 * 0.486)  # nominal plant (randomisation off) x 1.5
    still, _ = load_log(out / "episodes" / "st-smc" / "axis-turbulence_value-none_seed10000.npz")
    rough, _ = load_log(out / "episodes" / "st-smc" / "axis-turbulence_value-severe_seed10000.npz")
    assert np.linalg.norm(still["wind"], axis=1) == pytest.approx(GRID.base_wind)  # steady 4.5 m/s, no Dryden
    assert np.std(rough["wind"], axis=0).max() > 0.2


def test_sweep_command(tmp_path):
    assert cli.main(["sweep", "--policies", "st-smc", "--seeds", "2", "--episode-s", "0.2", "--wind", "3",
                     "--turbulence", "light", "--mass", "--out", str(tmp_path), "--no-progress",
                     "--n-boot", "50"]) == 0
    md = (tmp_path / "sweep.md").read_text()
    assert "| 3.0 |  |" in md and "| light | ood |" in md and "mass and inertia" not in md
