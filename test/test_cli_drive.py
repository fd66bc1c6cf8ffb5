"""``rocker_bogie drive``: the JSON summary, the files it writes and its errors."""

import csv
import json

import numpy as np
import pytest

from rocker_bogie_sim.cli import main


def test_drive_json_summary_and_files(capsys, tmp_path):
    rc = main(
        [
            "drive",
            "--vehicle",
            "rocky3",
            "--terrain",
            "flat",
            "--x",
            "3.0",
            "--y",
            "2.5",
            "--goal",
            "3.6",
            "2.6",
            "--soil",
            "rock",
            "--json",
            "--out",
            str(tmp_path),
            "--plot",
            "--max-time",
            "60",
        ]
    )
    out = capsys.readouterr()
    assert rc == 0, out.err
    rep = json.loads(out.out)
    for key in (
        "outcome",
        "sim_time_s",
        "distance_m",
        "work_J",
        "energy_J",
        "efficiency",
        "max_roll_rad",
        "max_pitch_rad",
        "min_normal_force_N",
        "max_sinkage_m",
        "stop_hits",
    ):
        assert key in rep
    assert rep["outcome"] == "reached"
    # Wheel one starts 0.32 m from the goal and stops within 0.1 m of it.
    assert 0.2 < rep["distance_m"] < 0.32
    assert rep["efficiency"] is None  # no height gained on flat ground
    for name in ("run.csv", "run.npz", "summary.json", "side_profile.png", "time_series.png"):
        assert (tmp_path / name).stat().st_size > 0
    with (tmp_path / "run.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert float(rows[-1]["time"]) == pytest.approx(rep["sim_time_s"])
    assert "normal_force_front_left" in rows[0]
    data = np.load(tmp_path / "run.npz")
    assert data["normal_force"].shape[1:] == (1, 6)
    assert json.loads(str(data["summary_json"]))["outcome"] == "reached"


def test_drive_climbs_terrain_one(capsys):
    rc = main(
        [
            "drive",
            "--terrain",
            "terrain_I",
            "--height",
            "0.05",
            "--x",
            "2.1",
            "--goal",
            "3.4",
            "2.5",
            "--json",
        ]
    )
    rep = json.loads(capsys.readouterr().out)
    assert rc == 0 and rep["outcome"] == "reached"
    assert rep["height_gain_m"] == pytest.approx(0.05, abs=2e-3)
    assert 0 < rep["efficiency"] < 1


@pytest.mark.parametrize(
    "argv, words",
    [
        (["drive", "--goal", "9", "9"], "'goal'"),
        (["drive", "--speed", "-1"], "speed_min"),
        (["drive", "--plot"], "--plot needs --out"),
        (["drive", "--x", "4.95"], "cannot be placed"),
    ],
)
def test_drive_errors(capsys, argv, words):
    rc = main(argv)
    err = capsys.readouterr().err
    assert rc == 2 and words in err
