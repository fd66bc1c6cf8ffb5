"""A mission in process, without ROS: the simulator (one rover), the ``Navigator`` and the
look-ahead on one simulated clock (``run_mission``). It is the loop the three nodes run in
lockstep, and the unit of a campaign (``studies.campaign``).

Times are simulated seconds; positions m in the map frame; angles rad, REP-103.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Callable

import numpy as np

from ..errors import ParameterError
from .autonomy import AutonomyParams, Navigator
from .decisions import (
    Action,
    CommandLink,
    Observation,
    judgements_of,
    quiet_steps,
    rover_seen,
    straight_ahead,
)
from .lookahead import ComputeLatency, LookaheadParams, edge_step, evaluate_candidates, footprint_extent
from .params import ControllerParams, VehicleParams
from .planner import PlannerParams
from .simulator import RUNNING, STALLED, STATUS, Simulator
from .terrain import Terrain

__all__ = ["run_mission"]

#: s: two simulated times closer than this are the same control step.
_SAME_TIME = 1e-9


class _StateNow:
    """An observation's ``state`` when no ``on_step`` looks at it: the rover's model state at
    simulated time ``t`` (s), copied only when a look-ahead asks for it (in the control step
    it was observed in), not at every control step."""

    __slots__ = ("t",)

    def __init__(self, t: float):
        self.t = t


class _Camera:
    """The mast camera's frames fused into an elevation map at the camera's true pose, at
    ``rate`` frames per simulated second (``terrain_source`` ``sensed``)."""

    def __init__(
        self, sim: Simulator, terrain: Terrain, camera, rate: float, map_params, noise: bool, seed: int
    ):
        from ..sensors import RoverSensors
        from ..sensors.elevation_map import ElevationMap

        self.sensors = RoverSensors(sim, noise=noise, seed=seed, camera=camera)
        self.map = ElevationMap(terrain, map_params)
        self.rate = rate
        self.look(0.0)
        self.next_frame = 1.0 / rate

    def look(self, t_now: float) -> None:
        from ..sensors import matrix_quaternion

        pos, rot = self.sensors.camera_pose()
        self.map.fuse(self.sensors.camera_frame(), pos, matrix_quaternion(rot), t_now)

    def at(self, t: float) -> None:
        """Takes the frame due at simulated time ``t``, if one is."""
        if t >= self.next_frame - _SAME_TIME:
            self.look(t)
            self.next_frame = round(self.next_frame + 1.0 / self.rate, 9)


class _Mission:
    """The state of one mission in process: the simulator, the navigator, the look-ahead
    answers waiting for their simulated latency, and the run's counts."""

    def __init__(self, vehicle, terrain, start, goal, planner, params, lookahead, controller, opts):
        self.vehicle, self.terrain, self.opts = vehicle, terrain, opts
        self.ctrl = controller
        # the look-ahead drives as the rover is driven: the same controller (its time step too)
        self.la_ctrl = opts["lookahead_controller"] or controller
        self.lookahead = lookahead or LookaheadParams(joint_tolerance=self.la_ctrl.joint_tolerance)
        self.latency = opts["latency"] or ComputeLatency()
        self.sim = sim = Simulator(vehicle, terrain, controller, batch=1)
        st = sim.reset(start[0], start[1], start[2])
        if st[0] != RUNNING:
            raise ParameterError(
                "start", tuple(start), f"the rover cannot be placed there: {STATUS[int(st[0])]}"
            )
        sim.set_command(speed=0.0, curvature=0.0)  # at rest, as the simulator node resets it
        # the rover's state as a plain array (the same memory): a field of it read at every
        # control step costs a fraction of the recarray's attribute (``sim.status``, ...)
        self.state = sim.kernel_arrays["state"]
        self.camera = None
        if opts["terrain_source"] == "sensed":
            self.camera = _Camera(
                sim,
                terrain,
                opts["camera"],
                opts["camera_rate"],
                opts["map_params"],
                opts["sensor_noise"],
                opts["sensor_seed"],
            )
        self.nav = Navigator(
            terrain,
            planner,
            vehicle.track,
            params,
            1.0 / opts["control_rate"],
            sensed=None if self.camera is None else self.camera.map,
            footprint=footprint_extent(vehicle),
            hole=vehicle.r,
            edge=edge_step(vehicle),
        )
        self.nav.set_goal(goal)
        self.t_model0 = 0.0  # the world's time when the model's clock was at 0 (moved by unstall)
        self.held: list[tuple[float, int, list]] = []  # answers waiting: (time due, key, judgements)
        self.lookaheads = self.rover_steps = self.stalls = 0
        self.stalled = False
        self.link = CommandLink()  # the commands sent to the rover, as the planner node sends them
        self.last_aim: tuple | None = None  # the last aim point a plan gave

    def seen(self, rec):
        """The rover's pose (x, y), wheel one's centre and heading as the planner node sees them
        from the ground truth and the joints (``decisions.rover_seen``) in the record ``rec``."""
        position = (rec["x"][0], rec["y"][0], rec["z"][0])
        joints = {k: rec[k][0] for k in ("bogie_left", "bogie_right")}
        return rover_seen(self.vehicle, position, rec["quaternion"][0], rec["rocker_left"][0], **joints)

    def observe(self, t: float, copy_state: bool) -> Observation:
        """What the planner knows of the rover at simulated time ``t``; its ``state`` a copy
        of the rover's (``copy_state``) or, for the look-ahead alone, ``_StateNow``."""
        sim = self.sim
        rec = sim.record(as_dict=False).view(np.ndarray)  # a plain array's fields read faster
        cg, w1, yaw = self.seen(rec)
        return Observation(
            t,
            cg,
            w1,
            yaw,
            float(rec["speed"][0]),
            sim.state[0].copy() if copy_state else _StateNow(t),
            self.t_model0 + float(self.state["time"][0]),
        )

    def deliver(self, t: float) -> None:
        """Hands the navigator every answer due by ``t``."""
        for _, key, js in [h for h in self.held if h[0] <= t + _SAME_TIME]:
            self.nav.answer(key, js)
        self.held = [h for h in self.held if h[0] > t + _SAME_TIME]

    def judge(self, req, t: float) -> None:
        """Runs the look-ahead for ``req`` now; its answer is due ``latency`` later."""
        initial = req.state
        if isinstance(initial, _StateNow):
            if abs(initial.t - t) > _SAME_TIME:
                raise RuntimeError(f"a look-ahead of the state at {initial.t} s asked at {t} s")
            initial = self.sim.state[0].copy()
        res = evaluate_candidates(
            self.vehicle,
            self.terrain if req.seen is None else req.seen.terrain(self.terrain),
            req.start,
            req.targets,
            dataclasses.replace(self.lookahead, speed=req.speed_goal, arrive_radius=req.arrive_radius),
            self.la_ctrl,
            lead=req.lead,
            initial=initial,
            sensed=req.seen,
            unknown_cells=req.unknown_cells,
            threads=self.opts["threads"],
            wave=req.wave,
            order=req.order,
        )
        self.lookaheads += 1
        self.rover_steps += res.rover_steps
        self.held.append((t + self.latency.of(res.rover_steps), req.key, judgements_of(res.verdicts, req.t)))
        self.deliver(t)

    def drive(self, act: Action, obs: Observation, t: float) -> tuple[str, str] | None:
        """Commands the rover as ``act`` says, as the path_planner node does in lockstep: wheel
        one aimed at the action's point, or held (speed 0) toward the last one, or straight
        ahead of wheel one where ``obs`` sees it before the first plan, sent through the same
        ``CommandLink``; (outcome, detail) when the rover's run ended."""
        if act.aim is not None:
            self.last_aim = (float(act.aim[0]), float(act.aim[1]))
            aim, speed = self.last_aim, float(act.speed)
        else:
            aim, speed = self.last_aim or straight_ahead(obs.wheel_one, obs.yaw), 0.0
        if self.state["status"][0] == STALLED and not self.stalled:
            self.stalls, self.stalled = self.stalls + 1, True  # the rover stalled (once per stall)
        command = (speed, float(aim[0]), float(aim[1]))  # cmd_aim's [speed, x, y]
        if self.link.send(command, t):
            self.arrive(command, t)
        status = int(self.state["status"][0])
        if status != RUNNING and status != STALLED:
            status = STATUS[status]
            return status, f"the rover's run ended: {status}"
        return None

    def arrive(self, command: tuple[float, float, float], t: float) -> None:
        """What the simulator node does when a command [speed, x, y] arrives at simulated time
        ``t``: an aim point off the map is refused (nothing changes); otherwise wheel one aims
        at it, and a moving command starts a stalled rover again, the model's clock joining the
        world's (``nodes.simulator``'s on_cmd_aim)."""
        sim = self.sim
        speed, x, y = command
        if not self.terrain.contains(x, y):
            return
        sim.set_destination(np.array([x, y]))
        sim.set_command(speed=speed)
        if speed > 0.0 and self.state["status"][0] == STALLED:
            self.stalled = False
            sim.unstall()
            self.t_model0 = t - float(self.state["time"][0])

    def next_step(self, k: int, obs: Observation, period_ns: int) -> int:
        """The control step after step ``k`` (its index on the grid of ``period_ns`` ns), as the
        path_planner node schedules its own in lockstep: past the quiet steps
        (``decisions.quiet_steps``; on the true map only: on a sensed one every step looks at the
        newest frames)."""
        skip = 0 if self.camera is not None else quiet_steps(self.nav, obs, period_ns * 1e-9)
        return k + 1 + skip

    def run(self, max_time: float, period: float, on_step) -> dict[str, Any]:
        """Runs the mission's control steps (every ``period`` s of simulated time but the quiet
        ones, ``next_step``) until it ends; its summary."""
        period_ns = int(round(period * 1e9))
        last = -(-int(round(max_time * 1e9)) // period_ns)  # the first step at or past max_time
        k, t = 0, 0.0
        outcome, detail = "timeout", ""
        while t < max_time:
            if self.camera is not None:
                self.camera.at(t)
            obs = self.observe(t, copy_state=on_step is not None)
            self.deliver(t)
            act = self.nav.update(obs)
            if on_step is not None:
                on_step(t, obs, act)
            if act.request is not None:
                self.judge(act.request, t)
            if act.status is not None:
                state, detail, _ = act.status  # the last status said is the summary's detail
                if state in ("arrived", "stopped"):
                    outcome = state
                    break
            ended = self.drive(act, obs, t)
            if ended is not None:
                outcome, detail = ended
                break
            k_next = min(self.next_step(k, obs, period_ns), max(k + 1, last))
            self.sim.step_until(round(k_next * period, 9) - self.t_model0)
            k = self.first_step_after_an_end(k, k_next, period)
            t = round(k * period, 9)
        return self.summary(outcome, detail, t)

    def first_step_after_an_end(self, k: int, k_next: int, period: float) -> int:
        """Step ``k_next``, or, when the rover's run ended (tipped, off the map: the model stops
        there) within the quiet steps before it, the first control step that would have taken
        the model's last step (``step_until``'s rule: a step ending by the target, 1 ns
        allowed), the one at which running every control step notices the end, seeing the
        same rover (a rover whose run ended stays as it was)."""
        status = int(self.state["status"][0])
        if k_next == k + 1 or status == RUNNING or status == STALLED:
            return k_next
        end = float(self.state["time"][0])  # the model's own time at its last step
        j = k + 1
        while j < k_next and end > round(j * period, 9) - self.t_model0 + 1e-9:
            j += 1
        return j

    def summary(self, outcome: str, detail: str, t: float) -> dict[str, Any]:
        sim, nav = self.sim, self.nav
        rec = sim.record(as_dict=True)
        out = {
            "outcome": outcome,
            "detail": detail,
            "plans": nav.plans,
            **nav.promise_counts(),
            "promises": [r.as_dict() for r in nav.promises],
            "time_s": t,
            "distance_m": float(sim.totals.distance[0]),
            "energy_J": float(sim.energy[0]),
            "max_roll_rad": float(sim.totals.max_roll[0]),
            "max_pitch_rad": float(sim.totals.max_pitch[0]),
            "stalls": self.stalls,
            "rover_status": STATUS[int(sim.status[0])],
            "final": [float(rec["x"][0]), float(rec["y"][0]), float(rec["yaw"][0])],
            "wheel_one": [float(v) for v in sim.kin_record[0]["centres"][0, :2]],
            "lookaheads": self.lookaheads,
            "lookahead_rover_steps": self.rover_steps,
            "remembered": [list(p) for p in nav.memory.points],
            "terrain_source": self.opts["terrain_source"],
        }
        if self.camera is not None:
            out["map"] = self.camera.map.summary()
        return out


def run_mission(
    vehicle: VehicleParams,
    terrain: Terrain,
    start,
    goal,
    planner: PlannerParams | None = None,
    params: AutonomyParams | None = None,
    lookahead: LookaheadParams | None = None,
    controller: ControllerParams | None = None,
    lookahead_controller: ControllerParams | None = None,
    latency: ComputeLatency | None = None,
    control_rate: float = 10.0,
    max_time: float = 1200.0,
    on_step: Callable[[float, Any, Action], None] | None = None,
    terrain_source: str = "truth",
    camera=None,
    camera_rate: float = 5.0,
    map_params=None,
    sensor_noise: bool = True,
    sensor_seed: int = 0,
    threads: int | None = None,
) -> dict[str, Any]:
    """The mission in process: the simulator (one rover, the simulator's controller), the
    ``Navigator`` at ``control_rate`` per simulated second (but the quiet steps, skipped as the
    path_planner node skips them, ``decisions.quiet_steps``) and the look-ahead on the
    ``lookahead_controller`` (default: the simulator's own, so a verdict is the drive the
    rover will make), each request judged
    from the rover's own state and answered ``latency`` later (simulated). Ends when the
    planner arrives or stops, the rover's run ends (tipped, off the map), or at ``max_time``.
    Returns a summary: outcome, plans, promises, time, distance, energy, the final pose, the
    largest roll and pitch (rad) and how many times the rover stalled. ``threads``: the
    look-ahead's (default ``jit.threads()``; 1 where many missions share the cores).
    ``on_step(t, obs, act)``: called at every control step run with the observation (its ``state``
    a copy of the rover's model state) and the navigator's action.

    ``terrain_source`` ``sensed``: the planner and the look-ahead know only what the mast
    camera (``camera``: a ``sensors.CameraParams``, ``camera_rate`` frames per simulated
    second, ``sensor_noise``, ``sensor_seed``) has seen, fused into an elevation map
    (``sensors.elevation_map``, ``map_params``) at the camera's true pose; ``terrain`` is then
    the world the rover drives on and the prior map's lattice and soils. The summary adds the
    perception counts (``Navigator.perception_counts``) and the map's (``map``).
    """
    if terrain_source not in ("truth", "sensed"):
        raise ParameterError("terrain_source", terrain_source, "one of truth, sensed")
    # arrive_radius 0: an aim point never ends the run (the planner says when it arrived)
    ctrl = (controller or ControllerParams()).replace(arrive_radius=0.0, max_time=max_time)
    opts = dict(
        lookahead_controller=lookahead_controller,
        latency=latency,
        control_rate=control_rate,
        terrain_source=terrain_source,
        camera=camera,
        camera_rate=camera_rate,
        map_params=map_params,
        sensor_noise=sensor_noise,
        sensor_seed=sensor_seed,
        threads=threads,
    )
    m = _Mission(vehicle, terrain, start, goal, planner or PlannerParams(), params, lookahead, ctrl, opts)
    return m.run(max_time, 1.0 / control_rate, on_step)
