"""Mission campaigns (studies/campaign.py): the spec's checks, missions deterministic given
their seed, resuming, local and Dask runs giving the same rows, and the statistics against
hand-worked values."""

from __future__ import annotations

import json
import math
import os
import threading
import time

import pytest

from rocker_bogie_sim import cli
from rocker_bogie_sim.errors import ConfigError, ParameterError
from rocker_bogie_sim.model.planner import PlannerParams
from rocker_bogie_sim.studies import campaign as C

#: Short missions (2 m on a 6 m random plot, from the flat corner): a few seconds each.
SMALL = {
    "name": "small",
    "missions": 3,
    "seed": 7,
    "terrain": {"kind": "random", "L": 6.0, "U": 0.1, "P_max": [0.02, 0.05], "rock_fraction": [0.2, 0.6]},
    "goal": {"distance": 2.0, "heading": [0.5, 1.0]},
    "max_time": 200.0,
}


def comparable(rows):
    return {r["mission"]: {k: v for k, v in r.items() if k not in C.MACHINE_FIELDS} for r in rows}


# -- statistics, hand-worked ------------------------------------------------------------------


def test_wilson_interval_of_8_of_10():
    # p = 0.8, z^2 = 3.8415: centre (0.8 + 0.19207) / 1.38415 = 0.71674,
    # half 1.95996 / 1.38415 * sqrt(0.016 + 0.0096037) = 0.22658
    lo, hi = C.wilson_interval(8, 10)
    assert lo == pytest.approx(0.49016, abs=2e-5) and hi == pytest.approx(0.94332, abs=2e-5)
    assert C.wilson_interval(0, 20)[0] == 0.0 and C.wilson_interval(20, 20)[1] == 1.0


def test_fisher_exact_against_the_textbook_tables():
    # the lady tasting tea: [[3, 1], [1, 3]]: tables a = 0..4 have 1, 16, 36, 16, 1 in 70; two-sided
    # p sums those at most as likely as a = 3: 34/70
    assert C.fisher_exact(3, 1, 1, 3) == pytest.approx(34 / 70, rel=1e-9)
    # [[1, 9], [11, 3]]: two-sided p = 0.002759 (the classic worked example)
    assert C.fisher_exact(1, 9, 11, 3) == pytest.approx(0.0027594, rel=1e-4)
    assert C.fisher_exact(5, 5, 5, 5) == pytest.approx(1.0)


def test_mcnemar_exact_counts_only_the_discordant_missions():
    # b = 1, c = 9: 2 * (C(10, 0) + C(10, 1)) / 2^10 = 22 / 1024
    assert C.mcnemar_exact(1, 9) == pytest.approx(22 / 1024, rel=1e-12)
    assert C.mcnemar_exact(4, 4) == 1.0 and C.mcnemar_exact(0, 0) == 1.0


def _row(i, outcome, reason=None, **kw):
    r = {
        "mission": i,
        "outcome": outcome,
        "reason": reason or outcome,
        "terrain": {"kind": "random", "P_max": 0.01 * i, "seed": i},
        "start": {"x": 1.5, "y": 1.5},
        "goal": {"x": 8.5, "y": 1.5, "margin": 1.0},
        "start_pose": [0.0, 0.0, 0.0],
        "goal_xy": [10.0, 0.0],
        "final": [5.0, 2.0, 0.0],
        "time_s": 100.0 + i,
        "energy_J": 1.0 + i,
        "distance_m": 9.0,
        "progress": 0.5,
        "vehicle": "rocky3",
        "vehicle_overrides": {},
        "faults": "",
    }
    r.update(kw)
    return r


def test_report_counts_rates_reasons_and_where_failures_end():
    rows = [_row(i, "arrived") for i in range(6)] + [
        _row(6, "stopped", "no_safe_ray"),
        _row(7, "stopped", "no_safe_ray"),
        _row(8, "tipped", stalls=2),
        _row(9, "off_map"),
    ]
    rep = C.report(rows)
    assert rep["missions"] == 10 and rep["arrived"] == 6 and rep["success_rate"] == 0.6
    assert rep["success_ci95"] == list(C.wilson_interval(6, 10))
    assert rep["failure_reasons"] == {"no_safe_ray": 2, "tipped": 1, "off_map": 1}
    assert rep["tipped"] == 1 and rep["missions_with_stalls"] == 1
    assert rep["arrived_time_s"]["median"] == pytest.approx(102.5)  # 100 ... 105
    # every failure ended at (5, 2) on a start (0, 0) -> goal (10, 0) line: half way, 2 m left
    w = rep["failures_where"]["no_safe_ray"]
    assert w["along_fraction"]["mean"] == pytest.approx(0.5) and w["across_m"]["mean"] == pytest.approx(2.0)
    bins = rep["success_by_draw"]["terrain.P_max"]  # the drawn number that varies
    assert sum(b["missions"] for b in bins) == 10 and bins[0]["success_rate"] == 1.0


def test_the_report_plots_a_campaign_where_every_mission_arrived(tmp_path):
    """At n/n (and 0/n) the Wilson bound may lie a rounding error past the rate: the error bars
    are still drawn (matplotlib refuses a negative one)."""
    rows = [_row(i, "arrived") for i in range(10)]
    assert C.wilson_interval(10, 10)[1] < 1.0  # the rounding error the plot must survive
    files = C.write_report(rows, tmp_path)
    assert (tmp_path / "report.png").stat().st_size > 0 and json.loads((tmp_path / "report.json").read_text())
    assert files["plot"] == str(tmp_path / "report.png")


def test_compare_pairs_campaigns_on_the_same_worlds_else_fisher():
    a = [_row(i, "arrived" if i < 12 else "stopped", "no_safe_ray") for i in range(20)]
    b = [_row(i, "arrived" if i < 19 else "stopped", "no_safe_ray") for i in range(20)]
    out = C.compare(a, b)
    assert out["test"].startswith("exact McNemar") and (out["only_a_arrived"], out["only_b_arrived"]) == (
        0,
        7,
    )
    assert out["p_value"] == pytest.approx(2 / 2**7) and out["significant"]
    other = [dict(r, terrain={**r["terrain"], "seed": 1000 + r["mission"]}) for r in b]  # other worlds
    out = C.compare(a, other)
    assert out["test"].startswith("Fisher") and out["p_value"] == pytest.approx(C.fisher_exact(12, 8, 19, 1))


@pytest.mark.parametrize(
    "outcome, detail, reason",
    [
        ("arrived", "wheel one at (1, 2)", "arrived"),
        ("stopped", "no safe ray in every view from (1.00, 2.00): ...", "no_safe_ray"),
        ("stopped", "every ray of the scan leaves the map (reduce ...)", "scan_off_map"),
        ("stopped", "no answer from the traversability node within 30 s", "no_answer"),
        ("tipped", "the rover's run ended: tipped", "tipped"),
    ],
)
def test_reason_of(outcome, detail, reason):
    assert C.reason_of(outcome, detail) == reason


# -- the spec ---------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "change, field, says",
    [
        ({"speed": 1}, "speed", "unknown campaign field"),
        ({"missions": 0}, "missions", "[1, 10000000]"),
        ({"terrain": {"kind": "random", "P_max": [0.05, 0.01]}}, "terrain.P_max", "lo <= hi"),
        ({"terrain": {"kind": "mesh"}}, "terrain.kind", "random, preset, file"),
        ({"terrain": {"kind": "random", "height": 1.0}}, "terrain.height", "random terrain fields"),
        ({"goal": {"distance": 20.0, "heading": 0.5}}, "goal", "inside the map"),
        ({"planner": {"horizon": -1.0}}, "horizon", "horizon"),
        ({"faults": {"choice": []}}, "faults", "non-empty list"),
        ({"max_time": float("nan")}, "max_time", "finite"),
    ],
)
def test_a_bad_spec_names_the_field_and_what_is_allowed(change, field, says):
    with pytest.raises(ParameterError) as exc:
        C.load_spec({**SMALL, **change})
    assert exc.value.field == field and says in str(exc.value)


def test_a_malformed_spec_file_is_a_config_error(tmp_path):
    p = tmp_path / "bad.yaml"
    p.write_text("name: [unclosed\n")
    with pytest.raises(ConfigError, match="malformed YAML"):
        C.load_spec(p)


def test_mission_i_is_the_same_whatever_the_count_and_draws_within_the_ranges():
    few, many = C.load_spec(SMALL, 3), C.load_spec(SMALL, 50)
    assert few.digest == many.digest  # the count is not part of the campaign's identity
    assert C.missions(few) == C.missions(many, range(3))
    ms = C.missions(many)
    assert len({m["terrain"]["seed"] for m in ms}) == 50
    assert all(
        0.02 <= m["terrain"]["P_max"] <= 0.05 and 0.2 <= m["terrain"]["rock_fraction"] <= 0.6 for m in ms
    )
    for m in ms:  # the goal 2 m from the start, the rover facing it
        (sx, sy), (gx, gy) = (m["start"]["x"], m["start"]["y"]), (m["goal"]["x"], m["goal"]["y"])
        assert math.hypot(gx - sx, gy - sy) == pytest.approx(2.0)
        assert m["start"]["yaw"] == pytest.approx(math.atan2(gy - sy, gx - sx))
        assert 0.5 <= m["start"]["yaw"] <= 1.0
    assert C.load_spec({**SMALL, "seed": 8}).digest != few.digest


def test_a_preset_terrain_takes_its_start_and_goal():
    spec = C.load_spec({"name": "hill", "missions": 1, "terrain": "hill_ahead"})
    _, terrain, start, goal, _ = C._build(C.mission(spec, 0))
    assert terrain.name == "hill_ahead" and start == (1.0, 2.5, 0.0) and goal == (6.5, 2.5)


# -- running ----------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def serial_rows(tmp_path_factory):
    out = tmp_path_factory.mktemp("serial")
    C.run_campaign(C.load_spec(SMALL), out, jobs=1)
    return C.read_rows(out / "missions.jsonl")


def test_a_mission_row_reports_what_came_of_it(serial_rows):
    assert sorted(r["mission"] for r in serial_rows) == [0, 1, 2]
    for r in serial_rows:
        assert r["outcome"] in ("arrived", "stopped", "tipped", "off_map", "timeout", "no_start")
        assert r["reason"] == C.reason_of(r["outcome"], r["detail"])
        assert r["time_s"] > 0 and r["distance_m"] > 0 and r["energy_J"] > 0
        assert r["goal_distance_m"] == pytest.approx(2.0)
        left = math.hypot(r["goal_xy"][0] - r["wheel_one"][0], r["goal_xy"][1] - r["wheel_one"][1])
        assert r["goal_left_m"] == pytest.approx(left) and r["progress"] == pytest.approx(1 - left / 2.0)
        if r["outcome"] == "arrived":  # wheel one within the planner's arrive distance of the goal
            assert r["goal_left_m"] <= PlannerParams().arrive_distance


def test_the_same_mission_twice_gives_the_same_row(serial_rows):
    again = C.run_one(C.mission(C.load_spec(SMALL), 1))
    assert comparable([again]) == {1: comparable(serial_rows)[1]}


def test_local_processes_give_the_serial_rows(tmp_path, serial_rows):
    C.run_campaign(C.load_spec(SMALL), tmp_path, jobs=2)
    assert comparable(C.read_rows(tmp_path / "missions.jsonl")) == comparable(serial_rows)


def test_a_rerun_skips_finished_missions_and_a_cut_line_is_run_again(tmp_path, serial_rows):
    spec = C.load_spec(SMALL)
    path = tmp_path / "missions.jsonl"
    by = {r["mission"]: r for r in serial_rows}
    # missions 0 and 1 finished, mission 2 cut short by a kill while its line was written
    path.write_text(json.dumps(by[0]) + "\n" + json.dumps(by[1]) + "\n" + json.dumps(by[2])[:40])
    res = C.run_campaign(spec, tmp_path, jobs=1)
    assert (res["skipped"], res["ran"]) == (2, 1)
    assert comparable(C.read_rows(path)) == comparable(serial_rows)
    assert C.run_campaign(spec, tmp_path, jobs=1)["ran"] == 0
    with pytest.raises(ConfigError, match="not of this spec"):  # another spec's results
        C.run_campaign(C.load_spec({**SMALL, "seed": 99}), tmp_path, jobs=1)


def test_the_command_line_runs_reports_and_compares(tmp_path, capsys, serial_rows):
    spec = tmp_path / "small.yaml"
    spec.write_text(json.dumps({**SMALL, "missions": 2}))  # JSON is YAML
    assert (
        cli.main(["campaign", "run", str(spec), "--out", str(tmp_path / "a"), "--jobs", "1", "--json"]) == 0
    )
    rep = json.loads(capsys.readouterr().out)
    assert rep["ran"] == 2 and rep["report"]["missions"] == 2
    assert (tmp_path / "a" / "report.png").stat().st_size > 0
    assert cli.main(["campaign", "report", str(tmp_path / "a")]) == 0
    assert "arrived: success rate" in capsys.readouterr().out
    assert cli.main(["campaign", "compare", str(tmp_path / "a"), str(tmp_path / "a")]) == 0
    assert "exact McNemar" in capsys.readouterr().out
    bad = tmp_path / "bad.yaml"
    bad.write_text(json.dumps({**SMALL, "goal": {"distance": 50.0, "heading": 0.5}}))
    assert cli.main(["campaign", "run", str(bad), "--out", str(tmp_path / "b")]) == 2
    assert "goal" in capsys.readouterr().err


@pytest.mark.slow
def test_a_dask_cluster_gives_the_same_rows_and_survives_a_killed_worker(tmp_path, serial_rows):
    from distributed import Client, LocalCluster

    spec = C.load_spec({**SMALL, "missions": 6})
    C.run_campaign(spec, tmp_path / "local", jobs=1, on_row=None)
    local = C.read_rows(tmp_path / "local" / "missions.jsonl")
    assert comparable(local)[0] == comparable(serial_rows)[0]
    killed = []
    with LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address="127.0.0.1:0"
    ) as cl:
        with Client(cl) as client:
            client.run(C.run_one, dict(C.mission(spec, 0), max_time=1.0))  # kernels loaded

            def kill_one():
                path = tmp_path / "dask" / "missions.jsonl"
                while not (path.exists() and path.read_text().count("\n") >= 1):
                    time.sleep(0.05)
                pid = sorted(client.run(os.getpid).items())[0][1]
                killed.append(pid)
                os.kill(pid, 9)

            t = threading.Thread(target=kill_one, daemon=True)
            t.start()
            res = C.run_campaign(spec, tmp_path / "dask", scheduler=client)
            t.join(timeout=5)
    rows = C.read_rows(tmp_path / "dask" / "missions.jsonl")
    assert killed and res["ran"] == 6 and sorted(r["mission"] for r in rows) == list(range(6))
    assert comparable(rows) == comparable(local)


def test_a_sensed_campaign_draws_a_sensor_seed_per_mission_and_builds_the_camera():
    spec = C.load_spec(
        {
            "name": "seen",
            "missions": 5,
            "terrain": "hidden_drop",
            "perception": {
                "terrain_source": "sensed",
                "camera": {"width": 160, "height": 120, "horizon": 3.0},
            },
        }
    )
    ms = C.missions(spec)
    assert len({m["perception"]["sensor_seed"] for m in ms}) == 5
    assert len({C.world(m) for m in ms}) == 1  # the same world, only the sensors' noise differs
    *_, settings = C._build(ms[0])
    assert settings["terrain_source"] == "sensed" and settings["camera"].width == 160
    assert settings["sensor_seed"] == ms[0]["perception"]["sensor_seed"] and settings["sensor_noise"] is True
    truth = C.missions(C.load_spec(SMALL))
    assert all("sensor_seed" not in m["perception"] for m in truth)
    # the terrain's seed does not move when the perception changes
    sensed_small = C.load_spec({**SMALL, "perception": {"terrain_source": "sensed"}})
    assert [m["terrain"]["seed"] for m in C.missions(sensed_small)] == [m["terrain"]["seed"] for m in truth]


@pytest.mark.parametrize(
    "perception, field",
    [
        ({"source": "sensed"}, "perception.source"),
        ({"terrain_source": "lidar"}, "perception.terrain_source"),
        ({"terrain_source": "sensed", "camera": {"width": 0}}, "width"),
        ({"terrain_source": "sensed", "camera_rate": 0.0}, "perception.camera_rate"),
    ],
)
def test_a_bad_perception_section_names_the_field(perception, field):
    with pytest.raises(ParameterError) as exc:
        C.load_spec({**SMALL, "perception": perception})
    assert exc.value.field == field


def test_a_lookahead_controller_changes_only_the_lookahead_and_keeps_the_worlds():
    a = C.load_spec(SMALL)
    b = C.load_spec({**SMALL, "lookahead_controller": {"dt": 0.1}})
    ma, mb = C.missions(a), C.missions(b)
    assert [C.world(m) for m in ma] == [C.world(m) for m in mb]  # paired in compare
    *_, sa = C._build(ma[0])
    *_, sb = C._build(mb[0])
    assert sa["lookahead_controller"] is None
    assert sb["lookahead_controller"].dt == 0.1 and sb["controller"].dt == sa["controller"].dt == 0.05
    assert sb["lookahead_controller"].arrive_radius == 0.0
    with pytest.raises(ParameterError):
        C.load_spec({**SMALL, "lookahead_controller": {"dt": 5.0}})


def test_skipping_the_quiet_control_steps_changes_nothing(monkeypatch):
    """``run_mission`` skips the control steps that cannot change a decision, as the planner
    node does (``decisions.quiet_steps``): mars_like_waves mission 145, a straight drive at the
    goal that passes its promise's track and is then held to progress (1 cm nearer the goal
    within promise_lag), ends the same with every control step run."""
    from rocker_bogie_sim.model import mission as M
    from rocker_bogie_sim.resources import share_dir

    spec = C.load_spec(share_dir() / "config" / "campaigns" / "mars_like_waves.yaml")
    m = C.mission(spec, 145)
    vehicle, terrain, start, goal, settings = C._build(m)

    def run():
        steps = []
        out = M.run_mission(
            vehicle, terrain, start, goal, control_rate=m["control_rate"], max_time=m["max_time"],
            threads=1, on_step=lambda t, obs, act: steps.append(t), **settings,
        )  # fmt: skip
        return out, len(steps)

    def decided(out):  # a promise's largest deviation and lag seen are measured at the steps run
        seen = ("max_deviation_m", "max_lag_s")
        out = dict(out)
        for key in ("promises", "broken"):
            out[key] = [{k: v for k, v in r.items() if k not in seen} for r in out[key]]
        return json.dumps(out, sort_keys=True, default=str)

    skipping, ran = run()
    monkeypatch.setattr(M, "quiet_steps", lambda *a, **k: 0)
    every, ran_all = run()
    assert ran < ran_all / 2  # most control steps were quiet
    assert skipping["outcome"] == "stopped" and len(skipping["promises"]) > 5
    rule = "the straight drive to the goal made no progress"  # the rule this mission exercises
    assert any(r["why"].startswith(rule) for r in skipping["promises"])
    assert decided(skipping) == decided(every)


def test_a_run_that_ended_in_quiet_steps_is_noticed_where_every_step_would_notice_it():
    """The rover tipped (its model stopped at its own time ``end``) within control steps the
    mission skipped: the mission goes on from the first step at whose target ``step_until``
    would have taken the model's last step (a step ending by the target, 1 ns allowed), as a
    run of every control step notices it, not at the next step it had planned."""
    from types import SimpleNamespace

    import numpy as np

    from rocker_bogie_sim.model import mission as M
    from rocker_bogie_sim.model.simulator import RUNNING, STALLED, TIPPED

    def step(status, end, k=10, k_next=20, t_model0=0.0):
        state = np.zeros(1, [("status", "i8"), ("time", "f8")])
        state["status"], state["time"] = status, end
        me = SimpleNamespace(state=state, t_model0=t_model0)
        return M._Mission.first_step_after_an_end(me, k, k_next, 0.1)

    assert step(TIPPED, 1.2345) == 13  # ended in (1.2, 1.3]: noticed at 1.3 s
    assert step(TIPPED, 1.3) == 13 and step(TIPPED, 1.3 + 5e-10) == 13  # by the target, 1 ns allowed
    assert step(TIPPED, 1.3 + 2e-9) == 14
    assert step(TIPPED, 1.05) == 11  # never before the step after the last one run
    assert step(TIPPED, 5.0) == 20  # never after the step it had planned
    assert step(TIPPED, 0.7345, t_model0=0.5) == 13  # the model's clock restarted 0.5 s late
    assert step(RUNNING, 1.2345) == 20 and step(STALLED, 1.2345) == 20  # still on: the planned step
    assert step(TIPPED, 1.2345, k=12, k_next=13) == 13  # nothing skipped
