"""The compiled kernels against the numpy model they replaced (test/fixtures/README.md), and the
properties of compiled execution: batches equal single runs, results do not depend on the thread
count, the uncompiled (NUMBA_DISABLE_JIT=1) mode computes the same, and the cache never serves
code older than the sources."""

import json
import os
import shutil
import subprocess
import sys
import textwrap
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from rocker_bogie_sim.errors import ParameterError
from rocker_bogie_sim.model.params import ControllerParams, load_vehicle
from rocker_bogie_sim.model.records import model_record
from rocker_bogie_sim.model.simulator import RUNNING, Simulator
from rocker_bogie_sim.model.terrain import load_terrain
from rocker_bogie_sim.model.views import settle_problems

FIXTURES = Path(__file__).parent / "fixtures"
ROCKY = load_vehicle("rocky3")


# Two rest problems (the body height solved too) of rovers released over terrain_V's and
# terrain_VI's crevasses, with bogies at their +/- 1 rad stops: the numpy settle found a balance
# after 326 and 166 iterations, deep in its rescue rounds, where the path is chaotic; with the
# kernels' rounding it takes another and ends its ten rounds unsolved (returning its best
# iterate; the rover then starts from there). Given more rounds one of them "converges" with
# the body rolled by 367 rad: there is no sane balance near those starts.
_CHAOTIC_REST = {876, 1306}


def test_the_settle_solves_every_problem_the_numpy_settle_solved():
    f = np.load(FIXTURES / "settle_problems.npz")
    problems = f["problems"].view(np.recarray)
    names = [str(n) for n in f["terrain_names"]]
    solved_old = f["converged"] | f["rate_limited"]
    assert solved_old.all() and len(problems) == 2210
    conv = np.zeros(len(problems), bool)
    lim = np.zeros(len(problems), bool)
    q = np.zeros_like(f["q"])
    for k, name in enumerate(names):
        sel = f["terrain"] == k
        res, _ = settle_problems(model_record(ROCKY), load_terrain(name), problems[sel])
        conv[sel], lim[sel], q[sel] = res.converged, res.rate_limited, res.q
    unsolved = set(np.flatnonzero(~(conv | lim)).tolist())
    assert unsolved <= _CHAOTIC_REST
    assert all(
        problems.with_height[i] and names[f["terrain"][i]] in ("terrain_V", "terrain_VI")
        for i in _CHAOTIC_REST
    )
    # Every other problem solved the same way: balanced, or balanced with a joint held at its
    # per-step box.
    rest = np.array([i not in _CHAOTIC_REST for i in range(len(problems))])
    assert (conv == f["converged"])[rest].all() and (lim == f["rate_limited"])[rest].all()
    # The same equilibrium: the kernels round differently from numpy, and a few problems whose
    # balance is soft (a wheel against a crevasse wall) land a little apart.
    dq = np.abs(q[:, :9] - f["q"][:, :9]).max(-1)
    deep_rescue = f["iterations"] > 100  # the numpy settle solved these only after 100 iterations
    near = rest & ~deep_rescue
    assert np.median(dq[near]) < 1e-9
    assert np.quantile(dq[near], 0.99) < 1e-6
    assert dq[near].max() < 2e-3
    # A rest problem the numpy settle solved only deep in its rescue rounds (over 100
    # iterations) has more than one balance within reach, and which one a path that long ends
    # on turns on rounding: there the kernels land on the same one or find another, provided
    # the numpy one is still a balance of theirs (solved from it, the rover stays within 2e-3).
    deep = np.flatnonzero(rest & deep_rescue)
    assert len(deep) == 3  # 837, 848, 863; every other problem took the numpy settle 93 or fewer
    for i in deep[dq[deep] >= 2e-3]:
        pb = problems[i : i + 1].copy()
        pb.q[0] = f["q"][i]
        res, _ = settle_problems(model_record(ROCKY), load_terrain(names[f["terrain"][i]]), pb)
        assert res.converged[0] or res.rate_limited[0], i
        assert np.abs(res.q[0, :9] - f["q"][i, :9]).max() < 2e-3, i


def test_the_settle_rescans_only_wheels_that_moved_and_changes_no_result():
    """Within one settle a wheel exactly where it was keeps its contact instead of being
    rescanned. Exact or not at all: 75 fixture problems (45 of them rescued) solve bit for bit as
    they did when every wheel was scanned at every evaluation (``settle_rescan_reference.npz``,
    solved one at a time at 9a3d6a9), every output and every contact field; problems solved one
    after another on one work record, each followed by itself on stiffer tires, equal each
    solved alone; and the final contacts are those a full scan at the solution gives."""
    from rocker_bogie_sim.model.kinematics import Configuration, forward_kinematics
    from rocker_bogie_sim.model.views import tire_contact_forces

    f = np.load(FIXTURES / "settle_problems.npz")
    ref = np.load(FIXTURES / "settle_rescan_reference.npz")
    names = [str(n) for n in f["terrain_names"]]
    mr = model_record(ROCKY)
    index = ref["index"]
    assert len(index) == 75 and (ref["iterations"] > 8).sum() == 45
    for name in ("mars_random", "terrain_V", "terrain_VI"):
        t = load_terrain(name)
        rows = np.flatnonzero(np.array([names[f["terrain"][i]] == name for i in index]))
        problems = f["problems"].view(np.recarray)[index[rows]]
        stiffer = problems.copy()
        stiffer.k_e *= 1.5  # each problem again next, the same wheels on other tires
        together, con = settle_problems(mr, t, np.stack([problems, stiffer], 1).reshape(-1).view(np.recarray))
        for j, r in enumerate(rows):
            alone, con_alone = settle_problems(mr, t, problems[j : j + 1])
            for key in ("q", "residual", "iterations", "converged", "rate_limited", "at_stop", "tractive"):
                a, b = getattr(alone, key)[0], getattr(together, key)[2 * j]
                assert np.array_equal(a, ref[key][r], equal_nan=True), (name, r, key)
                assert np.array_equal(a, b, equal_nan=True), (name, r, key)
            for key in con.dtype.names:
                assert np.array_equal(con_alone[key][0], ref["contacts"][key][r], equal_nan=True), (
                    name,
                    r,
                    key,
                )
                assert np.array_equal(con_alone[key][0], con[key][2 * j], equal_nan=True), (name, r, key)
        kin = forward_kinematics(ROCKY, Configuration.from_array(together.q))
        full = tire_contact_forces(
            t,
            kin.wheel_centres,
            kin.wheel_heading,
            kin.wheel_up,
            mr.r,
            np.repeat(np.stack([problems.k_e, stiffer.k_e], 1).reshape(-1), 6).reshape(-1, 6),
            mr.tire_travel,
            mr.rim_k,
        )
        for key in con.dtype.names:
            got = np.asarray(getattr(full, key))
            want = np.asarray(con[key]) != 0 if key == "off_map" else np.asarray(con[key])
            assert np.array_equal(got, want, equal_nan=True), (name, key)


def test_a_kept_contact_carries_every_field_of_its_wheel():
    """The settle's rescan keeps a wheel's contact by copying it between work slots: every field
    of ``CONTACT_T`` (one added later included), for that wheel only."""
    import numba

    from rocker_bogie_sim.model.contact import CONTACT_T, copy_wheel_contact

    @numba.njit
    def copy(src, dst, w):
        copy_wheel_contact(src[0], dst[0], w)

    rng = np.random.default_rng(7)
    src, dst = np.zeros(1, CONTACT_T), np.zeros(1, CONTACT_T)
    for name in CONTACT_T.names:
        src[name] = (
            rng.integers(1, 9, src[name].shape)
            if src[name].dtype.kind == "i"
            else rng.normal(size=src[name].shape)
        )
    copy(src, dst, 4)
    for name in CONTACT_T.names:
        assert np.array_equal(dst[name][0, 4], src[name][0, 4]), name
        assert not np.any(np.delete(dst[name][0], 4, axis=0)), name


# Drives that part from the numpy model's: the rover stands stalled against a crevasse's far
# wall, its settles rate limited and rescued, where a difference of rounding (1e-15) grows to a
# few millimetres over hundreds of steps (from step 500 of 525 on terrain_V, 355 of 732 on
# terrain_VI), and the bogies rocking against the wall end up to 18 mrad apart. The outcome is
# the same.
_PARTING = {("terrain_V", "readme"), ("terrain_VI", "readme")}


def test_drives_over_every_terrain_end_as_the_numpy_model_ended():
    """The thesis's traction law as the numpy model ran it (motors without limits, its
    assumption 11). Two rules came after it: a stalled
    rover comes to rest where its traction balances instead of swinging about that point, and
    the controller's force grows from what the tires gave (anti-windup). A drive in which the
    first never acted must end where the numpy model's ended; one in which it did, stalled as
    that one did (its resting place is its own)."""
    ref = json.loads((FIXTURES / "drive_reference.json").read_text())["drives"]
    assert len(ref) == 24
    exact = 0
    for r in ref:
        vehicle = replace(load_vehicle(r["vehicle"]), motor_stall_torque=None, motor_no_load_speed=None)
        sim = Simulator(
            vehicle, load_terrain(r["terrain"]), ControllerParams(max_time=300.0, traction_law="thesis")
        )
        sim.reset(*r["start"], goal=r["goal"])
        sim.run(record=False)
        summary = sim.summary()[0]
        end = sim.record()
        where = (r["terrain"], r["kind"])
        assert summary["outcome"] == r["outcome"], where
        if summary["stall_rests"]:
            assert summary["outcome"] == "stalled", where
            continue
        exact += 1
        f = r["final"]
        dpos = np.hypot(float(end["x"][0]) - f["x"], float(end["y"][0]) - f["y"])
        dang = max(
            abs(float(end[k][0]) - f[k]) for k in ("yaw", "roll", "pitch", "bogie_left", "bogie_right")
        )
        if where in _PARTING:  # measured: 1.9 mm, 3.0 mrad of attitude, a bogie 18 mrad apart
            datt = max(abs(float(end[k][0]) - f[k]) for k in ("yaw", "roll", "pitch"))
            assert dpos < 5e-3 and datt < 5e-3 and dang < 0.05, where
        else:
            assert dpos < 1e-3 and dang < 1e-3 and summary["steps"] == r["steps"], where
    assert exact >= 19  # measured: 19 of 24 never came to a stalled rest


def _runs(terrain, B, threads, steps=40):
    rng = np.random.default_rng(4)
    sim = Simulator(ROCKY, terrain, ControllerParams(max_time=1e5), batch=B, threads=threads)
    x0, x1, y0, y1 = terrain.bounds
    sim.reset(
        rng.uniform(x0 + 0.35 * (x1 - x0), x0 + 0.65 * (x1 - x0), B),
        rng.uniform(y0 + 0.35 * (y1 - y0), y0 + 0.65 * (y1 - y0), B),
        rng.uniform(-0.3, 0.3, B),
    )
    sim.set_command(speed=0.05, curvature=np.linspace(-0.3, 0.3, B))
    rec = sim.run(max_time=steps * 0.05)
    return sim, rec


@pytest.mark.parametrize("terrain", ["terrain_I", "mars_random"])
def test_a_batch_on_two_threads_equals_its_rovers_run_alone(terrain):
    t = load_terrain(terrain)
    batch, rec = _runs(t, 4, threads=2)
    assert batch.parallel
    for b in range(4):
        rng = np.random.default_rng(4)
        x0, x1, y0, y1 = t.bounds
        xs = rng.uniform(x0 + 0.35 * (x1 - x0), x0 + 0.65 * (x1 - x0), 4)
        ys = rng.uniform(y0 + 0.35 * (y1 - y0), y0 + 0.65 * (y1 - y0), 4)
        yaws = rng.uniform(-0.3, 0.3, 4)
        one = Simulator(ROCKY, t, ControllerParams(max_time=1e5), batch=1)
        one.reset(xs[b], ys[b], yaws[b])
        one.set_command(speed=0.05, curvature=np.linspace(-0.3, 0.3, 4)[b])
        r1 = one.run(max_time=40 * 0.05)
        n = len(r1["time"])
        for key in (
            "x",
            "y",
            "z",
            "yaw",
            "roll",
            "pitch",
            "bogie_left",
            "normal_force",
            "tractive_force",
            "power",
        ):
            assert np.array_equal(rec[key][:n, b], r1[key][:, 0]), key  # bit for bit


def test_results_do_not_depend_on_the_thread_count():
    t = load_terrain("mars_random")
    _, one = _runs(t, 8, threads=1)
    _, two = _runs(t, 8, threads=2)
    for key in one:
        assert np.array_equal(one[key], two[key], equal_nan=True), key


def test_every_simulator_hands_the_kernels_arrays_of_one_dtype_object_per_record():
    # The arrays the kernels take carry the modules' own dtype objects in every Simulator: an
    # equal dtype that is another object cost ~25 us per kernel call (``jit.kernel_array``).
    from rocker_bogie_sim.model.records import MODEL_T
    from rocker_bogie_sim.model.rover_state import RECORD_T, ROVER_T, STEP_WORK_T

    t = load_terrain("terrain_I")
    sims = [Simulator(ROCKY, t, ControllerParams(max_time=1.0), batch=b) for b in (1, 1, 3)]
    for sim in sims:
        arrays = sim.kernel_arrays
        assert arrays["models"].dtype is MODEL_T
        assert arrays["state"].dtype is ROVER_T and arrays["work"].dtype is STEP_WORK_T
        assert arrays["no_record"].dtype is RECORD_T
        # ... and the recarray views the Python API reads are the same memory.
        assert np.shares_memory(sim.state, arrays["state"]) and np.shares_memory(sim.work, arrays["work"])
        assert np.shares_memory(sim.models, arrays["models"])
    sims[1].reset(2.0, 2.5, 0.0)
    sims[1].set_command(speed=0.05, curvature=0.0)
    rec = sims[1].run(max_time=0.5)
    assert rec["time"][-1] == pytest.approx(0.5, abs=0.06) and len(rec["x"]) > 2
    assert sims[1].record(as_dict=False).dtype.names == RECORD_T.names


_SMALL_CASE = textwrap.dedent("""
    import json, numpy as np
    from rocker_bogie_sim.model.params import load_vehicle
    from rocker_bogie_sim.model.simulator import Simulator
    from rocker_bogie_sim.model.terrain import specified_terrain
    ramp = {"type": "up_ramp", "x": 1.05, "base": 0.2, "height": 0.03}
    t = specified_terrain({"size": [2.0, 2.0], "resolution": 0.05, "features": [ramp]}, name="small")
    sim = Simulator(load_vehicle("rocky3"), t)
    sim.reset(0.9, 1.0, 0.05)
    sim.set_command(speed=0.05, curvature=0.2)
    sim.step(3)
    rec = sim.record()
    print(json.dumps({k: np.asarray(v, float).tolist() for k, v in rec.items()}))
""")


@pytest.mark.slow
def test_the_uncompiled_mode_computes_what_the_compiled_one_does():
    outs = []
    for disable in ("0", "1"):
        env = dict(os.environ, NUMBA_DISABLE_JIT=disable)
        p = subprocess.run(
            [sys.executable, "-c", _SMALL_CASE], capture_output=True, text=True, env=env, timeout=900
        )
        assert p.returncode == 0, p.stderr[-3000:]
        outs.append(json.loads(p.stdout))
    compiled, python = outs
    assert compiled["x"][0] > 0.9  # it moved
    for key in compiled:
        assert np.allclose(compiled[key], python[key], rtol=1e-9, atol=1e-12), key


_HEIGHT_PROBE = textwrap.dedent("""
    import json
    import numpy as np
    from rocker_bogie_sim.model import jit
    from rocker_bogie_sim.model.views import contacts_batch, tire_contact_forces
    from rocker_bogie_sim.model.terrain import specified_terrain
    t = specified_terrain({"size": [1.0, 1.0], "resolution": 0.05}, name="flat")
    c = tire_contact_forces(t, np.array([0.5, 0.5, 0.05]), np.array([1.0, 0, 0]), np.array([0, 0, 1.0]),
                            0.0587, 600.0)
    print(json.dumps({"force": float(c.magnitude), "cache": str(jit.cache_dir()),
                      "hits": sum(contacts_batch.stats.cache_hits.values())}))
""")


@pytest.mark.slow
def test_the_cache_serves_no_stale_code_and_works_from_a_read_only_install(tmp_path):
    # A copy of the package, read-only as in a colcon install, with its own cache folder. The
    # kernel probed (contact.py) calls the terrain lookup in another file (surface.py); editing
    # that callee must recompile, not serve the cached kernel.
    import rocker_bogie_sim

    src = Path(rocker_bogie_sim.__file__).parent
    pkg = tmp_path / "site" / "rocker_bogie_sim"
    shutil.copytree(src, pkg, ignore=shutil.ignore_patterns("__pycache__"))
    repo = src.parent
    for folder in ("config", "msg_defs"):
        if (repo / folder).is_dir():
            shutil.copytree(repo / folder, tmp_path / "site" / folder)
    env = dict(
        os.environ,
        PYTHONPATH=str(tmp_path / "site"),
        ROCKER_BOGIE_CACHE_DIR=str(tmp_path / "cache"),
        PYTHONDONTWRITEBYTECODE="1",
    )

    def probe():
        p = subprocess.run(
            [sys.executable, "-c", _HEIGHT_PROBE],
            capture_output=True,
            text=True,
            env=env,
            timeout=600,
            cwd=tmp_path,
        )
        assert p.returncode == 0, p.stderr[-3000:]
        return json.loads(p.stdout)

    def set_read_only(ro: bool):
        for path in [pkg, *pkg.rglob("*")]:
            mode = path.stat().st_mode
            path.chmod(mode & ~0o222 if ro else mode | 0o200)

    set_read_only(True)
    try:
        first = probe()
        again = probe()
        assert (
            first["hits"] == 0 and again["hits"] >= 1 and again["force"] == first["force"]
        )  # compiled, then loaded
        assert first["force"] == pytest.approx(600.0 * (0.0587 - 0.05), rel=1e-6)
        # Lower the ground by 1 cm in the terrain lookup: the wheel is pressed 1 cm less.
        set_read_only(False)
        surface_py = pkg / "model" / "surface.py"
        text = surface_py.read_text()
        old = "return pl[k, 0] + u * pl[k, 1] + v * pl[k, 2]\n"  # plane_height, inlined where called
        assert text.count(old) == 1
        surface_py.write_text(text.replace(old, "return pl[k, 0] + u * pl[k, 1] + v * pl[k, 2] - 0.01\n"))
        set_read_only(True)
        edited = probe()
        assert edited["hits"] == 0 and edited["cache"] != first["cache"]  # a fresh compile in a fresh folder
        assert edited["force"] == pytest.approx(0.0, abs=1e-9)  # the rim now clears the lowered ground
    finally:
        set_read_only(False)


@pytest.mark.parametrize("threads, every", [(1, 1), (2, 1), (2, 3)])
def test_a_run_records_the_state_of_every_step_and_repeats_a_finished_rovers_last(threads, every):
    # Three rovers on mars_random with goals 0.6, 1.0 and 1.6 m ahead finish at different steps;
    # chunks of 12 steps make them finish inside and before later chunks. A run's rows are
    # the records step() then record() give after each step, and a rover that has finished
    # keeps its final record in every later row (the kernel copies it instead of recomputing).
    t = load_terrain("mars_random")
    ctrl = ControllerParams(dt=0.2, max_time=60.0)
    x, y = np.array([5.0, 5.0, 5.0]), np.array([4.6, 5.0, 5.4])
    goals = np.stack([x + np.array([0.6, 1.0, 1.6]), y], -1)

    def fresh():
        sim = Simulator(ROCKY, t, ctrl, batch=3, threads=threads)
        sim.reset(x, y, 0.0, goal=goals)
        return sim

    sim = fresh()
    rec = sim.run(record=True, record_every=every, chunk=12)
    stepped = fresh()
    rows = [stepped.record()]
    while np.any(stepped.status == RUNNING):
        for _ in range(every):
            stepped.step()
        rows.append(stepped.record())
    steps = sim.state.steps.copy()
    assert len(set(steps.tolist())) == 3 and steps.max() > 2 * 12  # finished at three steps
    assert rec["x"].shape[0] >= len(rows)
    for name in rec:  # every field
        want = np.stack([r[name] for r in rows])
        assert np.array_equal(rec[name][: len(rows)], want, equal_nan=True), name
        assert np.array_equal(
            rec[name][len(rows) :], np.broadcast_to(want[-1], rec[name][len(rows) :].shape), equal_nan=True
        ), name
    for b in range(3):  # each rover's rows after its last step are its final record
        last = -(-int(steps[b]) // every)
        assert np.all(rec["x"][last:, b] == sim.record()["x"][b])
    only = fresh().run(record=True, record_every=every, chunk=12, fields=("x", "pitch"))
    assert sorted(only) == ["pitch", "x"]
    assert np.array_equal(only["x"], rec["x"]) and np.array_equal(only["pitch"], rec["pitch"])
    with pytest.raises(ParameterError, match="fields"):
        fresh().run(fields=("x", "no_such_field"))


def test_the_modules_left_out_of_the_cache_hash_hold_nothing_compiled():
    # An edit to a module left out of jit.source_hash keeps the compiled cache, which is only
    # sound when no kernel can depend on it: it defines no kernel and no hashed module imports it.
    import ast

    from rocker_bogie_sim.model import jit

    model_dir = Path(jit.__file__).parent
    left_out = {name.removesuffix(".py") for name in jit.UNCOMPILED_MODULES}
    assert left_out and all((model_dir / f"{m}.py").is_file() for m in left_out)
    for path in sorted(model_dir.glob("*.py")):
        tree = ast.parse(path.read_text())
        imported = set()
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.level == 1:
                imported |= {node.module} if node.module else {a.name for a in node.names}
            if path.stem in left_out and isinstance(node, ast.FunctionDef):
                decorators = {getattr(d, "id", getattr(d, "attr", "")) for d in node.decorator_list}
                assert not decorators & {"kernel", "inline_kernel", "parallel_kernel", "njit", "jit"}, (
                    f"{path.name}: {node.name} is compiled, so {path.name} must be hashed"
                )
        if path.stem not in left_out:
            assert not imported & left_out, f"{path.name} imports {imported & left_out}: hash them too"


def test_old_caches_are_pruned_only_when_asked_and_the_recent_ones_kept(tmp_path, monkeypatch):
    """``prune_old_caches`` (run by ``rocker_bogie compile``, never by importing) removes the
    folders of other sources unused for two weeks beyond the three most recent, and never this
    version's folder."""
    import os
    import time

    from rocker_bogie_sim.model import jit

    monkeypatch.setenv("ROCKER_BOGIE_CACHE_DIR", str(tmp_path))
    current = jit.cache_dir()
    current.mkdir(parents=True)
    old = time.time() - 30 * 86400.0
    others = []
    for k in range(6):  # other versions' folders, k days older than a month ago
        p = tmp_path / f"other{k}"
        p.mkdir()
        os.utime(p, (old - k * 86400.0, old - k * 86400.0))
        others.append(p)
    fresh = tmp_path / "fresh"
    fresh.mkdir()  # used now: kept whatever its rank
    os.utime(current, (old - 99 * 86400.0, old - 99 * 86400.0))  # this version: never removed
    removed = jit.prune_old_caches()
    assert sorted(removed) == sorted(others[2:])  # fresh, other0 and other1 are the three kept
    assert current.is_dir() and fresh.is_dir() and others[0].is_dir() and others[1].is_dir()
    assert jit.prune_old_caches() == []
