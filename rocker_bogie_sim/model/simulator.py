"""The quasi-static simulator: B rovers on one terrain with one vehicle, stepped together.

A thin batched Python API over the compiled per-rover step (``step.py``): the rovers' state is
one ``ROVER_T`` array, the vehicle and controller one ``MODEL_T`` record, and a call runs all
rovers in compiled code (on the thread pool for B > 1). ``Simulator.reset`` places every rover
(Sec. 2.3), releases it from rest with the brakes on (static forces, Sec. 3.1; the tires
compressed so that they carry the weight) and fixes the effective tire-ground stiffness
(assumption 35). ``Simulator.step`` advances every running rover by one (speed-dependent) time
step; ``run`` steps until all have finished (arrived, stalled, tipped, left the map, timed out)
without Python between steps. Rovers that have finished stop changing while the others go on.
B = 1 is the same code.

Steering per rover is one of: aim wheel one at a destination (Eq. 2.5-2.6, the default),
follow a curvature, hold wheel one's steering angle, or turn in place at a yaw rate; the other
wheels follow by quasi-Ackerman steering each step.
"""

from __future__ import annotations

import hashlib
import logging
from concurrent.futures import ThreadPoolExecutor
from types import SimpleNamespace
from typing import Any, Callable, Sequence

import numba
import numpy as np

from ..errors import ParameterError
from . import jit
from .codes import (
    EVENTS,
    HALT_REASONS,
    HALTED,
    NO_PLACEMENT,
    OFF_MAP,
    REACHED,
    RUNNING,
    STALLED,
    STATUS,
    TIMEOUT,
    TIPPED,
    Mode,
)
from .contact import TireContact
from .interference import part_names
from .kinematics import Q_X, Q_Y, Q_YAW, Q_Z, Configuration, Kinematics, forward_kinematics
from .mass import MassProperties, mass_properties
from .params import ControllerParams, VehicleParams
from .records import MODEL_T, fault_fields_into, model_record
from .rover_state import RECORD_T, ROVER_PARTS, ROVER_T, RUN_START, STEP_WORK_T
from .soils import SAND_BEKKER
from .step import (
    margins_of,
    records_of,
    reset_serial,
    step_parallel,
    step_serial,
    step_until_serial,
)
from .terrain import Terrain
from .traction import TRACTION_LIMITS, time_step_of
from .window import window_figures

__all__ = [
    "Simulator",
    "STATUS",
    "EVENTS",
    "Mode",
    "RUNNING",
    "REACHED",
    "STALLED",
    "TIPPED",
    "TIMEOUT",
    "OFF_MAP",
    "NO_PLACEMENT",
    "HALTED",
    "HALT_REASONS",
    "compile_model",
    "STATE_LAYOUT",
    "state_bytes",
    "state_from_bytes",
]

log = logging.getLogger("rocker_bogie_sim.model")

#: What a new run (``begin_run``) clears: the totals, the look-ahead's bookkeeping and the
#: feature window's tracking (``ROVER_PARTS``), to ``RUN_START`` or zero.
_RUN_FIELDS = ROVER_PARTS["totals"] + ROVER_PARTS["lookahead"] + ROVER_PARTS["window"]
_CMD = {
    "mode": "mode",
    "goal": "goal",
    "curvature": "curvature",
    "yaw_rate": "cmd_yaw_rate",
    "wheel_one": "wheel_one",
    "speed_min": "speed_min",
    "speed_max": "speed_max",
}


#: The layout of a rover's state as bytes (``state_bytes``): ROVER_T's hash, so that a state
#: is only read back by a model with the same record.
STATE_LAYOUT = "ROVER_T/" + hashlib.sha256(repr(ROVER_T.descr).encode()).hexdigest()[:16]


def state_bytes(state: np.ndarray) -> bytes:
    """One rover's ``ROVER_T`` record as bytes (``STATE_LAYOUT``; native byte order)."""
    rec = np.ascontiguousarray(np.asarray(state).reshape(1))
    if rec.dtype != ROVER_T:
        raise ParameterError("state", rec.dtype, "must be a ROVER_T record")
    return rec.view(np.uint8).tobytes()


def state_from_bytes(data: bytes, layout: str = STATE_LAYOUT) -> np.ndarray:
    """The ``ROVER_T`` record ``state_bytes`` wrote; ParameterError for another layout or size."""
    if layout != STATE_LAYOUT:
        raise ParameterError("layout", layout, f"must be {STATE_LAYOUT} (this model's rover state)")
    if len(data) != ROVER_T.itemsize:
        raise ParameterError("state", f"{len(data)} bytes", f"must be {ROVER_T.itemsize} bytes")
    return np.frombuffer(bytes(data), ROVER_T)[0].copy()


class _FieldView:
    """Attribute access to named fields of the rover state (views, batched (B, ...))."""

    def __init__(self, sim: "Simulator", names: dict[str, str]):
        object.__setattr__(self, "_sim", sim)
        object.__setattr__(self, "_names", names)

    def __getattr__(self, name):
        try:
            return self._sim.state[self._names[name]]
        except KeyError:
            raise AttributeError(name) from None

    def __setattr__(self, name, value):
        self._sim.state[self._names[name]] = value


class Simulator:
    """Batched quasi-static rocker-bogie simulator (thesis Appendix A, assumptions 1-36)."""

    def __init__(
        self,
        vehicle: VehicleParams,
        terrain: Terrain,
        controller: ControllerParams | None = None,
        batch: int = 1,
        hold_yaw: bool = False,
        threads: int | None = None,
        limits=None,
    ):
        """``hold_yaw``: keep every rover's heading fixed (the thesis's tip-over runs held the yaw
        so that the rover met the hill square on); lateral slip still acts. ``threads``: how
        many threads a batched call runs on (default ``jit.threads()``: ``$ROCKER_BOGIE_THREADS``
        or all cores; more than the cores numba sees are cut to them, with a warning); results
        never depend on it. ``limits``: look-ahead limits
        (``lookahead.LookaheadParams``) that halt a rover at the step it crosses one."""
        if isinstance(batch, bool) or not isinstance(batch, (int, np.integer)) or batch < 1:
            raise ParameterError("batch", batch, "must be a whole number >= 1")
        if threads is not None and (
            isinstance(threads, bool) or not isinstance(threads, (int, np.integer)) or threads < 1
        ):
            raise ParameterError("threads", threads, "must be a whole number >= 1 (or None: the default)")
        self.vehicle = vehicle
        self.terrain = terrain
        self.ctrl = controller or ControllerParams()
        self.mass: MassProperties = mass_properties(vehicle)
        self.B = int(batch)
        self.hold_yaw = bool(hold_yaw)
        self.m_t = self.mass.total
        sand = next((s for s in terrain.soils if s.bekker is not None), None)
        self.model = model_record(
            vehicle,
            self.mass,
            self.ctrl,
            hold_yaw=self.hold_yaw,
            limits=limits,
            stiffness_bekker=sand.bekker if sand is not None else SAND_BEKKER,
        )
        self.threads = jit.threads() if threads is None else jit.clamp_threads(int(threads))
        self.parallel = self.B > 1 and self.threads > 1 and jit.jit_enabled()
        # The kernels take plain arrays of the module dtypes (``jit.kernel_array``: numba types a
        # recarray through its Python attribute hooks, and a recarray view's new dtype object
        # slowly); ``models``, ``state`` and ``work`` are recarray views of the same memory.
        models = np.zeros(1, MODEL_T)
        models[0] = self.model
        state = np.zeros(self.B, ROVER_T)
        work = np.zeros(self.B, STEP_WORK_T)  # per rover: its last settle problem stays there
        self.models, self.state, self.work = (a.view(np.recarray) for a in (models, state, work))
        self._models, self._state, self._work = (jit.kernel_array(a) for a in (models, state, work))
        self._no_record = jit.kernel_array(np.zeros((0, self.B), RECORD_T))
        self._taken = np.zeros(self.B, np.int64)
        self.totals = _FieldView(self, {k: k for k in ROVER_PARTS["totals"]})
        self.cmd = _FieldView(self, _CMD)
        self._ready = False
        self._kin_cache = None
        # the feature window: the terrain's main feature where it names one (``set_window``)
        extent = self.terrain.scenario.get("main_feature_extent")
        self.state.window = np.nan if extent is None else np.asarray(extent, float)

    # -- set-up --------------------------------------------------------------------------------
    @property
    def kernel_arrays(self) -> dict[str, np.ndarray]:
        """The plain arrays the compiled kernels take, of the modules' own dtype objects
        (``jit.kernel_array``): ``models``, ``state``, ``work`` (of which the attributes of the
        same names are recarray views) and the empty record buffer ``no_record``."""
        return {
            "models": self._models,
            "state": self._state,
            "work": self._work,
            "no_record": self._no_record,
        }

    def set_window(self, x_first, x_last) -> None:
        """The feature window of every rover (``window.track_window_of``): from wheel one
        reaching x = ``x_first`` (m, the feature's first node) to every wheel past x = ``x_last``
        (its last); None for none. Takes effect at the next ``reset``."""
        if x_first is None:
            self.state.window = np.nan
            return
        x = np.array([x_first, x_last], float)
        if not (np.all(np.isfinite(x)) and x[0] <= x[1]):
            raise ParameterError("window", (x_first, x_last), "must be finite x (m), first <= last")
        self.state.window = x

    def reset(self, x, y, yaw, goal=None) -> np.ndarray:
        """Place the B rovers at body poses (x, y, yaw) (m, rad) and settle them at rest.

        ``goal`` (B, 2) or (2,): wheel one's destination (m); without it the rovers hold a
        straight course. Returns a copy of the status array; rovers that cannot be placed (off the map,
        beyond the stops) get ``no_placement`` / ``off_map`` and never move.
        """
        B = self.B
        x, y, yaw = (np.ascontiguousarray(np.broadcast_to(np.asarray(v, float), (B,))) for v in (x, y, yaw))
        for name, v in (("x", x), ("y", y), ("yaw", yaw)):
            if not np.all(np.isfinite(v)):
                raise ParameterError(name, v, "start pose must be finite")
        st = self.state
        st.mode, st.goal, st.curvature, st.cmd_yaw_rate, st.wheel_one = Mode.CURVATURE, np.nan, 0.0, 0.0, 0.0
        st.speed_min, st.speed_max = self.ctrl.speed_min, self.ctrl.speed_max
        st.time_limit = np.inf
        if goal is not None:
            self.set_destination(goal)
        if self.parallel:  # one rover per task, as ``_run_shared``
            ter, state, work = self.terrain.arrays, self._state, self._work
            self._shared(
                lambda b: reset_serial(
                    self._models,
                    ter,
                    state[b : b + 1],
                    work[b : b + 1],
                    x[b : b + 1],
                    y[b : b + 1],
                    yaw[b : b + 1],
                )
            )
        else:
            reset_serial(self._models, self.terrain.arrays, self._state, self._work, x, y, yaw)
        self._ready = True
        self._kin_cache = None
        return self.status.copy()

    def adopt(self, other: "Simulator", rover: int = 0) -> None:
        """Every rover takes rover ``rover`` of ``other`` as it is now (its whole state and its
        last settle problem, so each goes on exactly as that rover would): a look-ahead's
        candidates branch off one rover's drive (``lookahead.Lead``). ``other`` must run the
        same vehicle, terrain and controller, its ``arrive_radius`` apart (where a run ends is
        each simulator's own: a lead runs with none)."""
        theirs = other.model.copy()
        theirs["arrive_radius"] = self.model["arrive_radius"]
        if theirs.tobytes() != self.model.tobytes() or other.terrain is not self.terrain:
            raise ParameterError("other", other, "must simulate the same vehicle, controller and terrain")
        other._require_reset("adopt()")
        self.state[:] = other.state[rover]
        self._work[:] = other._work[rover]
        self._ready = True
        self._kin_cache = None

    def start_from(self, state: np.ndarray) -> np.ndarray:
        """Every rover takes ``state`` (one ``ROVER_T`` record: a running rover's whole state,
        e.g. another simulator's ``state[0]``, ``state_from_bytes``) and begins a new run from
        it: moving as that rover was (configuration, contacts, speeds, steering, the tire-ground
        stiffness of its own reset, its stall clock), with the run's time, totals and limits
        from zero (``begin_run``). Each rover's settle work starts from a placement at that
        pose. Returns a copy of the status array."""
        rec = np.asarray(state)
        if rec.dtype != ROVER_T or rec.size != 1:
            raise ParameterError("state", rec.dtype, "must be one ROVER_T record (model.rover_state.ROVER_T)")
        rec = rec.reshape(())
        if not np.all(np.isfinite(rec["q"])):
            raise ParameterError("state", rec["q"], "configuration q must be finite")
        q = rec["q"]
        self.reset(float(q[Q_X]), float(q[Q_Y]), float(q[Q_YAW]))  # fills each rover's settle work
        self.state[:] = rec
        self.begin_run()
        return self.status.copy()

    def begin_run(self) -> None:
        """Start a new run of every rover from its current state: time 0 (the stall clock's
        reference and the startup's of Eq. 3.12 moved with it: a moving rover gets no second
        start-up push), distance, work, attitude extremes, counts, events, the look-ahead's
        bookkeeping, the time limit and the feature window's tracking cleared; configuration,
        contacts, speeds, steering and the tire-ground stiffness kept. Commands stay as they
        were."""
        st = self.state
        t0 = st.time.copy()
        st.time = 0.0
        st.ref_time = st.ref_time - t0
        st.drive_time0 = st.drive_time0 - t0  # the startup (Eq. 3.12) was the drive's, not the run's
        st.start_z = st.q[:, Q_Z]
        st.start_xy = st.q[:, Q_X : Q_Y + 1]
        for name in _RUN_FIELDS:
            st[name] = RUN_START.get(name, 0)
        self._kin_cache = None

    def unstall(self, rovers=None) -> np.ndarray:
        """Let stalled rovers drive again (a stall is the controller's judgement, no progress
        for ``stall_time``, not damage): status back to running, the stall clock restarted
        where each is. Tipped rovers and rovers off the map stay as they are. Returns which
        rovers were stalled (B,) bool."""
        sel = self._sel(rovers) & (self.status == STALLED)
        st = self.state
        st.status[sel] = RUNNING
        st.ref_xy[sel] = st.q[sel, Q_X : Q_Y + 1]
        st.ref_yaw[sel] = st.q[sel, Q_YAW]
        st.ref_time[sel] = st.time[sel]
        st.rests_since_progress[sel] = 0
        st.rest_time[sel] = 0.0
        return sel

    def _call(self, parallel, serial, *args):
        if self.parallel:
            numba.set_num_threads(self.threads)
            parallel(self._models, self.terrain.arrays, self._state, self._work, *args)
        else:
            serial(self._models, self.terrain.arrays, self._state, self._work, *args)

    def _run_shared(self, n_steps, buf, every, taken) -> None:
        """``n_steps`` steps of every rover as ``step_parallel`` does, but shared out one rover
        at a time: ``threads`` threads each take the next rover's whole chunk when done (the
        kernels release the GIL). Rovers of one batch can differ in cost many times over (one
        rocking against a rock, one on open ground); ``prange`` gives each thread an equal
        contiguous share of them, which on the look-ahead's fans left one core idle for up to a
        third of the run. Each rover's steps and records are those of ``step_serial``."""
        ter, rows = self.terrain.arrays, buf.shape[0]

        def one(b: int) -> None:
            sub = np.empty((rows, 1), RECORD_T)  # every row is written (``step.step_serial``)
            step_serial(
                self._models,
                ter,
                self._state[b : b + 1],
                self._work[b : b + 1],
                n_steps,
                sub,
                every,
                taken[b : b + 1],
            )
            if rows:
                buf[:, b] = sub[:, 0]

        self._shared(one)

    def _shared(self, one) -> None:
        """``one(b)`` for every rover b on ``threads`` threads, each taking the next rover when
        done (the kernels release the GIL). A thread pool, not numba's: ``prange``'s OpenMP
        workers spin for a while after a parallel loop, on the cores these threads then need."""
        with ThreadPoolExecutor(max_workers=self.threads) as pool:
            for f in [pool.submit(one, b) for b in range(self.B)]:
                f.result()

    def set_destination(self, goal, rovers=None) -> None:
        """Wheel one aims at ``goal`` (x, y) m, proportional steering (Eq. 2.5-2.6)."""
        g = np.broadcast_to(np.asarray(goal, float), (self.B, 2))
        if not np.all(np.isfinite(g)):
            raise ParameterError("goal", goal, "must be finite (x, y) in m")
        x0, x1, y0, y1 = self.terrain.bounds
        if np.any((g[:, 0] < x0) | (g[:, 0] > x1) | (g[:, 1] < y0) | (g[:, 1] > y1)):
            raise ParameterError(
                "goal", goal, f"must lie on the map x in [{x0:g}, {x1:g}], y in [{y0:g}, {y1:g}] m"
            )
        sel = self._sel(rovers)
        self.state.goal[sel] = g[sel]
        self.state.mode[sel] = Mode.DESTINATION

    def set_faults(self, faults) -> None:
        """Replace the vehicle's faults (``params.parse_faults``: ``{"<wheel>.drive": "free" |
        "locked" | "torque_limit(T)", "<wheel>.steering": "stuck(A)", "<bogie>.stop":
        "broken"}``, ``"<wheel>.drive=locked,..."`` or () for none) for every rover from the
        next step on; the rovers' state is kept. ParameterError names a bad entry and leaves
        the faults as they were."""
        vehicle = self.vehicle.replace(faults=faults)
        fault_fields_into(self.models, vehicle)  # the (1,) array the kernels take, in place
        self.model = self.models[0]
        self.vehicle = vehicle

    def set_command(
        self, *, speed=None, curvature=None, yaw_rate=None, wheel_one_angle=None, rovers=None
    ) -> None:
        """Speed goal (m/s, >= 0) and one steering goal: curvature (1/m), a yaw rate (rad/s:
        with speed 0 the rover turns in place), or wheel one's steering angle (rad)."""
        sel = self._sel(rovers)
        st = self.state
        given = [
            k
            for k, v in (
                ("curvature", curvature),
                ("yaw_rate", yaw_rate),
                ("wheel_one_angle", wheel_one_angle),
            )
            if v is not None
        ]
        if len(given) > 1:
            raise ParameterError(
                given[1], locals()[given[1]], f"give one steering goal, not {' and '.join(given)}"
            )
        if speed is not None:
            v = np.broadcast_to(np.asarray(speed, float), (self.B,))
            if not np.all(np.isfinite(v)) or np.any(v < 0) or np.any(v > 5.0):
                raise ParameterError("speed", speed, "must be finite and in [0, 5] m/s")
            width = self.ctrl.speed_max - self.ctrl.speed_min
            st.speed_min[sel] = v[sel]
            # A zero goal is "stop": the band [0, 0], in which only braking acts.
            st.speed_max[sel] = np.where(v > 0.0, v + width, 0.0)[sel]
        if curvature is not None:
            k = np.broadcast_to(np.asarray(curvature, float), (self.B,))
            if not np.all(np.isfinite(k)) or np.any(np.abs(k) > 100.0):
                raise ParameterError("curvature", curvature, "must be finite and in [-100, 100] 1/m")
            st.curvature[sel] = k[sel]
            st.mode[sel] = Mode.CURVATURE
        if yaw_rate is not None:
            w = np.broadcast_to(np.asarray(yaw_rate, float), (self.B,))
            if not np.all(np.isfinite(w)) or np.any(np.abs(w) > 5.0):
                raise ParameterError("yaw_rate", yaw_rate, "must be finite and in [-5, 5] rad/s")
            vmin = st.speed_min
            in_place = vmin <= 0.0
            st.cmd_yaw_rate[sel] = w[sel]
            st.curvature[sel] = np.where(in_place, 0.0, w / np.maximum(vmin, 1e-9))[sel]
            st.mode[sel] = np.where(in_place & (w != 0.0), Mode.TURN_IN_PLACE, Mode.CURVATURE)[sel]
        if wheel_one_angle is not None:
            d = np.broadcast_to(np.asarray(wheel_one_angle, float), (self.B,))
            lim = self.ctrl.max_steer
            if not np.all(np.isfinite(d)) or np.any(np.abs(d) > lim):
                raise ParameterError(
                    "wheel_one_angle", wheel_one_angle, f"must be finite and in [-{lim:g}, {lim:g}] rad"
                )
            st.wheel_one[sel] = d[sel]
            st.mode[sel] = Mode.WHEEL_ONE

    def halt(self, rovers) -> None:
        """Stop running rovers from outside (status ``halted``): a caller's own limit was hit."""
        sel = self._sel(rovers) & (self.status == RUNNING)
        self.state.status[sel] = HALTED

    def _sel(self, rovers):
        sel = np.zeros(self.B, bool)
        if rovers is None:
            sel[:] = True
        else:
            sel[np.asarray(rovers)] = True
        return sel

    # -- stepping ------------------------------------------------------------------------------
    def _require_reset(self, what: str = "step()") -> None:
        if not self._ready:
            raise RuntimeError(f"call reset() before {what}")

    def step(self, steps: int = 1) -> None:
        """Advance every running rover by ``steps`` time steps (compiled; no record is built:
        ``record()`` gives the state as one)."""
        self._require_reset()
        if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 0:
            raise ParameterError("steps", steps, "must be a whole number >= 0")
        self._call(step_parallel, step_serial, int(steps), self._no_record, 1, self._taken)
        self._kin_cache = None

    def step_until(self, t_end: float, min_steps: int = 0, max_steps: int = 100_000) -> np.ndarray:
        """Step each running rover while its next step ends by ``t_end`` (s, simulated: its own
        ``time``), at least ``min_steps`` and at most ``max_steps`` times, in one compiled call
        (one rover after the other); returns the steps each took."""
        self._require_reset()
        taken = np.zeros(self.B, np.int64)
        step_until_serial(
            self._models,
            self.terrain.arrays,
            self._state,
            self._work,
            float(t_end),
            int(min_steps),
            int(max_steps),
            taken,
        )
        self._kin_cache = None
        return taken

    def next_dt(self) -> np.ndarray:
        """The time step (s) each rover's next step will take, from its speed (Fig. 5.1)."""
        return np.array([time_step_of(self.model, float(v)) for v in self.state.speed])

    def run(
        self,
        max_time: float | None = None,
        record: bool = True,
        progress: Callable[[float], Any] | None = None,
        record_every: int = 1,
        chunk: int = 256,
        fields: Sequence[str] | None = None,
    ) -> dict[str, np.ndarray]:
        """Step until every rover has finished or reached ``max_time`` (s, simulated; then
        ``timeout``). Returns the records stacked over steps (T, B, ...) when ``record``: the
        state before the first step, then every ``record_every``-th step's and the last; only
        the ``RECORD_T`` fields named in ``fields`` (None: all of them).
        ``progress`` is called with the fraction done between chunks of ``chunk`` steps."""
        self._require_reset("run()")
        limit = self.ctrl.max_time if max_time is None else float(max_time)
        if not limit > 0.0:  # NaN too
            raise ParameterError(
                "max_time", max_time, "must be a number of s > 0 (inf: until every rover finishes)"
            )
        names = RECORD_T.names if fields is None else tuple(fields)
        unknown = [f for f in names if f not in RECORD_T.names]
        if unknown:
            raise ParameterError("fields", unknown, f"must be record fields: {', '.join(RECORD_T.names)}")
        self.state.time_limit = limit
        every = max(1, int(record_every))
        chunk = max(every, int(chunk) // every * every)
        recs = [self._record_array()] if record else []
        taken = np.zeros(self.B, np.int64)
        while np.any(self.status == RUNNING):
            buf = jit.kernel_array(np.zeros((chunk // every if record else 0, self.B), RECORD_T))
            if self.parallel:
                self._run_shared(chunk, buf, every, taken)
            else:
                self._call(step_parallel, step_serial, chunk, buf, every, taken)
            if record:
                last = int(taken.max())
                rows = -(-last // every)
                if (
                    rows
                ):  # a last row past the final step holds the final state (finished rovers do not change)
                    recs.append(buf[:rows])
            if progress is not None:
                progress(float(np.min(np.where(self.status == RUNNING, self.time, limit)) / limit))
        self.state.time_limit = np.inf
        self._kin_cache = None
        if not record:
            return {}
        return {
            name: np.concatenate([r[name] if r.ndim == 2 else r[name][None] for r in recs], 0)
            for name in names
        }

    # -- the state -----------------------------------------------------------------------------
    # status, time, speed, last_dt, events, k_e and at_stop are live views of ``state``: they
    # change as the rovers step (copy one to keep it); ``config`` and ``contact`` are copies.
    @property
    def status(self) -> np.ndarray:
        """(B,) status codes (``STATUS``), a live view."""
        return self.state.status

    @property
    def time(self) -> np.ndarray:
        return self.state.time

    @property
    def speed(self) -> np.ndarray:
        return self.state.speed

    @property
    def last_dt(self) -> np.ndarray:
        return self.state.last_dt

    @property
    def events(self) -> np.ndarray:
        return self.state.events

    @property
    def k_e(self) -> np.ndarray:
        return self.state.k_e

    @property
    def at_stop(self) -> np.ndarray:
        return self.state.at_stop

    @property
    def start_z(self) -> np.ndarray:
        return self.state.start_z

    @property
    def rest_converged(self) -> np.ndarray:
        return self.state.rest_converged != 0

    @property
    def config(self) -> Configuration:
        """The rovers' configurations (batched (B,))."""
        return Configuration.from_array(self.state.q)

    @property
    def kin(self) -> Kinematics:
        """Kinematics of the current configurations, with the contact points and angles."""
        if self._kin_cache is None:
            k = forward_kinematics(self.vehicle, self.config, self.mass)
            c = self.contact
            self._kin_cache = Kinematics(
                **{**k.__dict__, "contact_points": c.point, "contact_angles": c.angle}
            )
        return self._kin_cache

    @property
    def kin_record(self) -> np.ndarray:
        """The rovers' kinematics now as the kernels keep them (``kinematics.KIN_T``, (B,)):
        ``kin`` without its Python rebuild, for a caller that needs a few fields at every
        publication (the sensors)."""
        return self._work["kin"]

    @property
    def contact(self) -> TireContact:
        """The rovers' tire contacts (batched (B, 6))."""
        return TireContact.from_records(self.state.contact)

    @property
    def last_traction(self) -> SimpleNamespace | None:
        """The last step's tire forces and motor figures (``traction.TRACTION_T`` fields, (B, 6))."""
        if not self.state.has_traction.any():
            return None
        t = self.state.traction
        out = {k: np.array(t[k]) for k in t.dtype.names}
        out["braking"] = out["braking"] != 0
        return SimpleNamespace(**out)

    @property
    def last_lateral(self) -> SimpleNamespace | None:
        """The last step's lateral dynamics (``motion.LATERAL_T`` fields)."""
        if not self.state.has_traction.any():
            return None
        t = self.state.lateral
        return SimpleNamespace(**{k: np.array(t[k]) for k in t.dtype.names})

    def stability_margin(self) -> np.ndarray:
        """Distance (m) from the vehicle's centre of gravity, projected along gravity, to the
        nearest edge of its support polygon (kernel ``step.stability_margin_of``), (B,);
        negative when outside, i.e. tipping over; -1 with a side's tires all off the ground."""
        self._require_reset("stability_margin()")
        out = np.empty(self.B)
        margins_of(self._models, self._state, self._work, out)
        return out

    # -- output --------------------------------------------------------------------------------
    def _record_array(self) -> np.ndarray:
        rec = np.zeros(self.B, RECORD_T)
        records_of(self._models, self._state, self._work, jit.kernel_array(rec))
        return rec.view(np.recarray)

    def record(self, as_dict: bool = True):
        """The current state as one step's record (arrays with a leading (B,) axis, SI units): a
        dict of copies, or (``as_dict`` False) the ``rover_state.RECORD_T`` array itself (the same
        keys; cheaper)."""
        self._require_reset("record()")
        rec = self._record_array()
        if not as_dict:
            return rec
        return {name: np.array(rec[name]) for name in RECORD_T.names}

    @property
    def energy(self) -> np.ndarray:
        """Each rover's motor energy so far (B,), J: the drive work plus the braking energy
        (docs/model.md Sec. 19)."""
        return self.state.work_drive + self.state.work_brake

    def feature_window(self, b: int = 0) -> dict[str, Any] | None:
        """Rover ``b``'s feature window figures so far (``window.window_figures``; None without
        a window)."""
        st = self.state[b]
        start = np.array([0.0, 0.0, 0.0, 0.0, 0.0, st.start_z])
        end = np.array([st.time, st.distance, st.work_drive, st.work_brake, st.work_resistance, st.q[2]])
        # p_2, the feature's height along the rover's path: the ground one node beyond its last
        # node less one node before its first (a crevasse's first node is at its bottom)
        y, u = float(st.start_xy[1]), self.terrain.resolution
        xs = np.array([st.window[0] - u, st.window[1] + u])
        h0, h1 = (float(v) for v in self.terrain.height(xs, np.array([y, y])))
        return window_figures(
            h1 - h0,
            st.window,
            int(st.window_phase),
            st.window_open,
            st.window_close,
            start,
            end,
            self.m_t * self.vehicle.g,
        )

    def summary(self) -> list[dict[str, Any]]:
        """One JSON-ready summary per rover."""
        self._require_reset("summary()")
        st = self.state
        out = []
        q = st.q
        gain = q[:, 2] - st.start_z
        energy = self.energy
        for b in range(self.B):
            # efficiency = work required / the motors' energy (Sec. 5.2, docs/model.md Sec. 19): the
            # potential energy gained, m_t g p_2, on every soil; beside it the figure that also
            # counts the work against the sand's rolling resistance as required
            lift = self.m_t * self.vehicle.g * max(float(gain[b]), 0.0)
            soil = float(st.work_resistance[b])
            eff = lift / float(energy[b]) if energy[b] > 0 and lift > 0 else None
            with_soil = (lift + soil) / float(energy[b]) if energy[b] > 0 and lift + soil > 0 else None
            out.append(
                {
                    "outcome": STATUS[int(st.status[b])],
                    "sim_time_s": float(st.time[b]),
                    "distance_m": float(st.distance[b]),
                    "work_J": float(st.work_drive[b]),
                    "braking_energy_J": float(st.work_brake[b]),
                    "energy_J": float(energy[b]),
                    "height_gain_m": float(gain[b]),
                    "resistance_work_J": soil,
                    "efficiency": eff,
                    "efficiency_with_soil_work": with_soil,
                    "max_roll_rad": float(st.max_roll[b]),
                    "max_pitch_rad": float(st.max_pitch[b]),
                    "min_normal_force_N": float(st.min_normal[b]) if np.isfinite(st.min_normal[b]) else None,
                    "max_sinkage_m": float(st.max_sinkage[b]),
                    "stop_hits": {
                        "steps": int(st.stop_steps[b]),
                        "first_time_s": None
                        if np.isnan(st.first_stop_time[b])
                        else float(st.first_stop_time[b]),
                    },
                    "side_lift_steps": int(st.side_lift_steps[b]),
                    "steps": int(st.steps[b]),
                    "not_converged_steps": int(st.not_converged[b]),
                    "rate_limited_steps": int(st.rate_limited[b]),
                    # what held the tires where the rover last came to rest stalled, else this step's
                    "traction_limit": TRACTION_LIMITS[
                        int(st.stall_limit[b] if st.stall_rests[b] else st.traction.limit[b])
                    ],
                    "stall_rests": int(st.stall_rests[b]),
                    "traction_limited_steps": int(st.limited_steps[b]),
                    "feature_window": self.feature_window(b),
                    "interference": {
                        "steps": int(st.interference_steps[b]),
                        "parts": part_names(st.interference_parts[b]),
                        "first_time_s": None
                        if np.isnan(st.first_interference_time[b])
                        else float(st.first_interference_time[b]),
                        "max_depth_m": float(st.interference_depth[b]),
                        "deepest_point": None
                        if not st.interference_steps[b]
                        else [float(v) for v in st.interference_point[b]],
                    },
                }
            )
        return out


def compile_model(logger: logging.Logger | None = None) -> float:
    """Load (or, after an install or an edit, compile) the model's kernels with a log line before
    and after, by placing and stepping one rover on a small flat terrain; returns the seconds
    it took. Nodes and the mission call it at start so they never sit silently compiling."""
    from .params import load_vehicle
    from .terrain import specified_terrain

    def warm():
        t = specified_terrain({"size": [1.0, 1.0], "resolution": 0.05}, name="warm-up")
        for batch in (1, 2):
            sim = Simulator(load_vehicle("rocky3"), t, batch=batch)
            sim.reset(0.5, 0.5, 0.0)
            sim.set_command(speed=0.05, curvature=0.0)
            sim.step()
            sim.run(max_time=0.1)

    return jit.timed_first_call("rover model", warm, logger)
