"""The offline command line, in-process and as the installed console script."""

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from rocker_bogie_sim.cli import main
from rocker_bogie_sim.model.params import WHEEL_NAMES

SCRIPT = Path(sys.executable).parent / "rocker_bogie"


def run(capsys, *argv):
    rc = main(list(argv))
    out = capsys.readouterr()
    return rc, out.out, out.err


def test_place_flat_json(capsys):
    rc, out, err = run(
        capsys,
        "place",
        "--vehicle",
        "rocky3",
        "--terrain",
        "flat",
        "--x",
        "1.5",
        "--y",
        "1.5",
        "--yaw",
        "0",
        "--json",
    )
    assert rc == 0, err
    rep = json.loads(out)
    assert set(rep["body"]) >= {"x", "y", "z", "roll", "pitch", "yaw"}
    assert rep["body"]["z"] == pytest.approx(0.0587 + 0.0937)
    assert rep["joints"] == {"rocker_left": 0.0, "rocker_right": 0.0, "bogie_left": 0.0, "bogie_right": 0.0}
    assert list(rep["wheels"]) == list(WHEEL_NAMES)
    # Rocky III's mass by hand (test_params: 4.9965 kg, "under 5 kg", Sec. 1.4) at Mars gravity.
    assert rep["total_mass"] == pytest.approx(4.9965, abs=1e-4)
    assert rep["weight"] == pytest.approx(4.9965 * 3.68, abs=1e-3)
    loads = [rep["wheels"][w]["normal_force"] for w in WHEEL_NAMES]
    assert loads[:3] == pytest.approx(loads[3:], rel=1e-9) and min(loads) > 0  # mirror sides, all six bear
    fl = rep["wheels"]["front_left"]
    assert fl["contact_point"] == pytest.approx([1.5 + 0.124 + 0.159, 1.5 + 0.125, 0.0])
    assert fl["contact_angle"] == 0.0 and fl["soil"] == "rock"


def test_place_defaults_to_the_terrains_start_and_takes_overrides(capsys):
    rc, out, err = run(
        capsys,
        "place",
        "--terrain",
        "terrain_I",
        "--height",
        "0.05",
        "--soil",
        "sand",
        "--set",
        "b=0.12",
        "--x",
        "2.35",
        "--speed",
        "0.05",
        "--radius",
        "1.0",
        "--json",
    )
    assert rc == 0, err
    rep = json.loads(out)
    assert rep["body"]["y"] == 2.5 and rep["wheels"]["middle_left"]["soil"] == "sand"
    assert rep["command"]["yaw_rate"] == pytest.approx(0.05)
    assert rep["wheels"]["front_left"]["steering_angle"] > rep["wheels"]["front_right"]["steering_angle"] > 0


def test_place_text_output(capsys):
    rc, out, _ = run(capsys, "place")
    assert rc == 0 and "front_left" in out and "sum of vertical loads" in out


@pytest.mark.parametrize(
    "argv, words",
    [
        (["place", "--terrain", "moon"], "unknown terrain 'moon'"),
        (["place", "--x", "nan"], "--x"),
        (["place", "--x", "4.95"], "off the map"),
        (["place", "--set", "r=-1"], "parameter 'r'"),
        (["place", "--set", "wheelbase=2"], "parameter 'wheelbase'"),
        (["place", "--terrain", "flat", "--height", "0.1"], "no main feature"),
        (
            ["place", "--vehicle", "rocky3_prototype", "--terrain", "terrain_VI", "--x", "2.6"],
            "mechanical stops",
        ),
    ],
)
def test_errors_go_to_stderr_with_a_non_zero_exit(capsys, argv, words):
    rc, out, err = run(capsys, *argv)
    assert rc == 2 and out == ""
    assert words in err


def test_malformed_vehicle_file(capsys, tmp_path):
    f = tmp_path / "v.yaml"
    f.write_text("base: rocky3\na: [1, 2\n")
    rc, _, err = run(capsys, "place", "--vehicle", str(f))
    assert rc == 2 and "malformed YAML" in err


@pytest.mark.slow
def test_console_script_from_the_venv():
    out = subprocess.run(
        [str(SCRIPT), "place", "--terrain", "side_slope", "--x", "2.0", "--json"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    rep = json.loads(out.stdout)
    assert rep["body"]["roll"] == pytest.approx(math.radians(15.0), abs=1e-6)
    bad = subprocess.run(
        [str(SCRIPT), "place", "--terrain", "nowhere"], capture_output=True, text=True, timeout=120
    )
    assert bad.returncode == 2 and "unknown terrain" in bad.stderr and bad.stdout == ""


def _strict(text):
    """json.loads that refuses NaN, Infinity and -Infinity (Python's json accepts them)."""

    def refuse(name):
        raise ValueError(f"{name} is not JSON")

    return json.loads(text, parse_constant=refuse)


def test_json_output_is_strict_non_finite_numbers_become_null(capsys):
    import numpy as np

    from rocker_bogie_sim.cli import finite_json, json_text

    data = {
        "a": math.nan,
        "b": [1.0, math.inf, -math.inf],
        "c": np.float64("nan"),
        "d": np.array([2.0, np.nan]),
        "e": (np.int64(3), "x"),
        "f": 0.5,
    }
    assert finite_json(data) == {
        "a": None,
        "b": [1.0, None, None],
        "c": None,
        "d": [2.0, None],
        "e": [3, "x"],
        "f": 0.5,
    }
    assert _strict(json_text(data))["d"] == [2.0, None]
    # the case of issue 18: a subnormal yaw rate (the model's steering geometry gives NaN there)
    rc, out, err = run(capsys, "place", "--speed", "0.1", "--yaw-rate", "5e-324", "--json")
    assert rc == 0, err
    rep = _strict(out)
    assert rep["command"]["lateral_acceleration"] in (None, 0.0)  # 0 once the model handles it
