"""The quasi-static simulator: B rovers on one terrain with one vehicle, stepped together.

``Simulator.reset`` places every rover (Sec. 2.3), releases it from rest with the brakes on
(static forces, Sec. 3.1; the tires compressed so that they carry the weight) and fixes the
effective tire-ground stiffness (assumption 35). ``Simulator.step`` advances every running
rover by one (speed-dependent) time step; rovers that have finished (arrived, stalled,
tipped, left the map, timed out) stop changing while the others go on. B = 1 is the same code.

Steering per rover is one of: aim wheel one at a destination (Eq. 2.5-2.6, the default),
follow a curvature, hold wheel one's steering angle, or turn in place at a yaw rate; the other
wheels follow by quasi-Ackerman steering each step.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import ParameterError
from .contact import static_contact_forces
from .dynamics import (
    Equilibrium, _merge, advance, initial_stiffness, lateral_slip, linear_accelerations, settle,
    motor_power, time_step, traction, traction_control, vertical_stiffness,
)
from .kinematics import (
    Kinematics, ackerman_pivot_x, body_rpy, contact_xy_level, place_batch,
    quasi_ackerman, wheel_one_steering, yaw_rate_from_wheel_one,
)
from .mass import MassProperties, mass_properties
from .params import LEFT, RIGHT, ControllerParams, VehicleParams
from .terrain import Terrain

__all__ = ["Simulator", "STATUS", "EVENTS", "Mode"]

#: Rover status codes (``Simulator.status``).
STATUS = {0: "running", 1: "reached", 2: "stalled", 3: "tipped", 4: "timeout", 5: "off_map", 6: "no_placement",
          7: "halted"}
RUNNING, REACHED, STALLED, TIPPED, TIMEOUT, OFF_MAP, NO_PLACEMENT, HALTED = range(8)
#: Event bits reported each step.
EVENTS = {"side_lift": 1, "tipped": 2, "stop_hit": 4, "stalled": 8, "arrived": 16, "off_map": 32,
          "not_converged": 64, "rate_limited": 128}


class Mode:
    """Steering modes."""

    DESTINATION = 0  # wheel one aims at a goal point (Eq. 2.5-2.6)
    CURVATURE = 1  # follow a path curvature (1/m, + = left)
    TURN_IN_PLACE = 2  # yaw at a rate about the Ackerman pivot, no forward speed
    WHEEL_ONE = 3  # hold wheel one's steering angle


@dataclass
class _Commands:
    mode: np.ndarray
    goal: np.ndarray  # (B, 2)
    curvature: np.ndarray
    yaw_rate: np.ndarray
    wheel_one: np.ndarray
    speed_min: np.ndarray
    speed_max: np.ndarray


@dataclass
class _Totals:
    distance: np.ndarray
    work_drive: np.ndarray
    work_brake: np.ndarray
    max_roll: np.ndarray
    max_pitch: np.ndarray
    min_normal: np.ndarray
    max_sinkage: np.ndarray
    stop_steps: np.ndarray
    first_stop_time: np.ndarray
    side_lift_steps: np.ndarray
    not_converged: np.ndarray  # steps whose joint balance was not found
    rate_limited: np.ndarray  # steps whose balance lay beyond the joints' per-step rate limit
    steps: np.ndarray


class Simulator:
    """Batched quasi-static rocker-bogie simulator (thesis Appendix A, assumptions 1-36)."""

    def __init__(self, vehicle: VehicleParams, terrain: Terrain, controller: ControllerParams | None = None,
                 batch: int = 1, hold_yaw: bool = False):
        """``hold_yaw``: keep every rover's heading fixed (the thesis's tip-over runs held the
        yaw so that the rover met the hill square on); lateral slip still acts."""
        if isinstance(batch, bool) or not isinstance(batch, (int, np.integer)) or batch < 1:
            raise ParameterError("batch", batch, "must be a whole number >= 1")
        self.vehicle = vehicle
        self.terrain = terrain
        self.ctrl = controller or ControllerParams()
        self.mass: MassProperties = mass_properties(vehicle)
        self.B = int(batch)
        self.hold_yaw = bool(hold_yaw)
        self.m_t = self.mass.total
        self._ready = False

    # -- set-up --------------------------------------------------------------------------------
    def reset(self, x, y, yaw, goal=None) -> np.ndarray:
        """Place the B rovers at body poses (x, y, yaw) (m, rad) and settle them at rest.

        ``goal`` (B, 2) or (2,): wheel one's destination (m); without it the rovers hold a
        straight course. Returns the status array; rovers that cannot be placed (off the map,
        beyond the stops) get ``no_placement`` / ``off_map`` and never move.
        """
        B = self.B
        x, y, yaw = (np.broadcast_to(np.asarray(v, float), (B,)).copy() for v in (x, y, yaw))
        for name, v in (("x", x), ("y", y), ("yaw", yaw)):
            if not np.all(np.isfinite(v)):
                raise ParameterError(name, v, "start pose must be finite")
        self.cmd = _Commands(
            mode=np.full(B, Mode.CURVATURE), goal=np.full((B, 2), np.nan), curvature=np.zeros(B),
            yaw_rate=np.zeros(B), wheel_one=np.zeros(B),
            speed_min=np.full(B, self.ctrl.speed_min), speed_max=np.full(B, self.ctrl.speed_max))
        if goal is not None:
            self.set_destination(goal)
        p = self.vehicle
        steering = np.zeros((B, 6))
        for _ in range(2):  # steering and placement iterate (Sec. 2.2)
            pl = place_batch(p, self.terrain, x, y, yaw, steering=steering, mass=self.mass)
            kin = dataclasses.replace(pl.kinematics, contact_points=pl.contact.point)
            xy = contact_xy_level(kin, pl.contact.point)
            steering = self._steering(kin, xy, np.zeros(B))[2]
        statics = static_contact_forces(pl.kinematics, self.mass, p.g)
        self.k_e = initial_stiffness(p, statics.normal_force, self.terrain)
        self.status = np.where(pl.ok, RUNNING, np.where(pl.reason == "off_map", OFF_MAP, NO_PLACEMENT)).astype(np.int8)
        ok = pl.ok
        cfg = pl.config
        mu = np.full((B, 6), 10.0)  # brakes on: friction does not limit the rest state
        eq = settle(p, self.mass, self.terrain, cfg, self.k_e, np.where(ok[:, None], statics.tractive_force, 0.0),
                    mu, np.zeros((B, 6)), with_height=True, tol=self.ctrl.joint_tolerance, active=ok, max_iter=40)
        self.config = eq.config
        self.kin = eq.kinematics
        self.contact = eq.contact
        self.at_stop = eq.at_stop
        self.start_z = self.config.z.copy()
        self.start_xy = np.stack([self.config.x, self.config.y], -1)
        self.speed = np.zeros(B)
        self.f_d = np.zeros(B)
        self.time = np.zeros(B)
        self.lat_vel = np.zeros(B)
        self.vert_vel = np.zeros(B)
        self.yaw_rate_now = np.zeros(B)
        self.ref_xy = self.start_xy.copy()
        self.ref_yaw = self.config.yaw.copy()
        self.ref_time = np.zeros(B)
        self.events = np.zeros(B, np.int32)
        self.unsupported_time = np.zeros(B)
        self.last_traction = None
        self.last_lateral = None
        self.last_dt = np.zeros(B)
        self.wheel_rate = np.zeros((B, 6))  # spin rate, rad/s (ground speed / r at mid-step)
        self.wheel_angle = np.zeros((B, 6))  # spin angle since reset, rad
        z = lambda: np.zeros(B)  # noqa: E731
        self.totals = _Totals(distance=z(), work_drive=z(), work_brake=z(), max_roll=z(), max_pitch=z(),
                              min_normal=np.full(B, np.inf), max_sinkage=z(), stop_steps=z(),
                              first_stop_time=np.full(B, np.nan), side_lift_steps=z(), not_converged=z(),
                              rate_limited=z(), steps=z())
        self.rest_converged = eq.converged | ~ok
        self._ready = True
        return self.status

    def set_destination(self, goal, rovers=None) -> None:
        """Wheel one aims at ``goal`` (x, y) m, proportional steering (Eq. 2.5-2.6)."""
        g = np.broadcast_to(np.asarray(goal, float), (self.B, 2))
        if not np.all(np.isfinite(g)):
            raise ParameterError("goal", goal, "must be finite (x, y) in m")
        x0, x1, y0, y1 = self.terrain.bounds
        if np.any((g[:, 0] < x0) | (g[:, 0] > x1) | (g[:, 1] < y0) | (g[:, 1] > y1)):
            raise ParameterError("goal", goal, f"must lie on the map x in [{x0:g}, {x1:g}], y in [{y0:g}, {y1:g}] m")
        sel = self._sel(rovers)
        self.cmd.goal[sel] = g[sel]
        self.cmd.mode[sel] = Mode.DESTINATION

    def set_command(self, *, speed=None, curvature=None, yaw_rate=None, wheel_one_angle=None, rovers=None) -> None:
        """Speed goal (m/s, >= 0) and one steering goal: curvature (1/m), a yaw rate (rad/s:
        with speed 0 the rover turns in place), or wheel one's steering angle (rad)."""
        sel = self._sel(rovers)
        given = [k for k, v in (("curvature", curvature), ("yaw_rate", yaw_rate), ("wheel_one_angle", wheel_one_angle))
                 if v is not None]
        if len(given) > 1:
            raise ParameterError(given[1], locals()[given[1]], f"give one steering goal, not {' and '.join(given)}")
        if speed is not None:
            v = np.broadcast_to(np.asarray(speed, float), (self.B,))
            if not np.all(np.isfinite(v)) or np.any(v < 0) or np.any(v > 5.0):
                raise ParameterError("speed", speed, "must be finite and in [0, 5] m/s")
            width = self.ctrl.speed_max - self.ctrl.speed_min
            self.cmd.speed_min[sel] = v[sel]
            # A zero goal is "stop": the band [0, 0], in which only braking acts.
            self.cmd.speed_max[sel] = np.where(v > 0.0, v + width, 0.0)[sel]
        if curvature is not None:
            k = np.broadcast_to(np.asarray(curvature, float), (self.B,))
            if not np.all(np.isfinite(k)) or np.any(np.abs(k) > 100.0):
                raise ParameterError("curvature", curvature, "must be finite and in [-100, 100] 1/m")
            self.cmd.curvature[sel] = k[sel]
            self.cmd.mode[sel] = Mode.CURVATURE
        if yaw_rate is not None:
            w = np.broadcast_to(np.asarray(yaw_rate, float), (self.B,))
            if not np.all(np.isfinite(w)) or np.any(np.abs(w) > 5.0):
                raise ParameterError("yaw_rate", yaw_rate, "must be finite and in [-5, 5] rad/s")
            vmin = self.cmd.speed_min
            in_place = vmin <= 0.0
            self.cmd.yaw_rate[sel] = w[sel]
            self.cmd.curvature[sel] = np.where(in_place, 0.0, w / np.maximum(vmin, 1e-9))[sel]
            self.cmd.mode[sel] = np.where(in_place & (w != 0.0), Mode.TURN_IN_PLACE, Mode.CURVATURE)[sel]
        if wheel_one_angle is not None:
            d = np.broadcast_to(np.asarray(wheel_one_angle, float), (self.B,))
            lim = self.ctrl.max_steer
            if not np.all(np.isfinite(d)) or np.any(np.abs(d) > lim):
                raise ParameterError("wheel_one_angle", wheel_one_angle, f"must be finite and in [-{lim:g}, {lim:g}] rad")
            self.cmd.wheel_one[sel] = d[sel]
            self.cmd.mode[sel] = Mode.WHEEL_ONE

    def halt(self, rovers) -> None:
        """Stop running rovers from outside (status ``halted``): a caller's own limit was hit."""
        sel = self._sel(rovers) & (self.status == RUNNING)
        self.status = np.where(sel, HALTED, self.status).astype(np.int8)

    def _sel(self, rovers):
        sel = np.zeros(self.B, bool)
        if rovers is None:
            sel[:] = True
        else:
            sel[np.asarray(rovers)] = True
        return sel

    # -- steering ------------------------------------------------------------------------------
    def _steering(self, kin: Kinematics, xy: np.ndarray, speed: np.ndarray):
        """Curvature (1/m), in-place yaw rate (rad/s), steering angles, wheel speeds (m/s),
        Ackerman pivot x (m) and the wheel speeds per unit forward speed."""
        p, cmd = self.vehicle, self.cmd
        px = ackerman_pivot_x(p, xy[..., 0])
        px = np.broadcast_to(np.asarray(px, float), (self.B,))
        wheel_one = xy[:, 0]
        # Destination: wheel one points at the goal (Eq. 2.5 with atan2, Eq. 2.6).
        c1 = kin.contact_points[:, 0] if kin.contact_points is not None else kin.wheel_centres[:, 0]
        delta_dest = wheel_one_steering(c1[:, :2], self._yaw(kin), cmd.goal, self.ctrl.max_steer)
        delta = np.where(cmd.mode == Mode.DESTINATION, delta_dest, cmd.wheel_one)
        delta = np.clip(delta, -self.ctrl.max_steer, self.ctrl.max_steer)
        kappa_w1 = yaw_rate_from_wheel_one(delta, 1.0, wheel_one, px)
        use_w1 = (cmd.mode == Mode.DESTINATION) | (cmd.mode == Mode.WHEEL_ONE)
        kappa = np.where(use_w1, kappa_w1, cmd.curvature)
        turn = np.where(cmd.mode == Mode.TURN_IN_PLACE, cmd.yaw_rate, 0.0)
        sol_dir = quasi_ackerman(xy, np.where(turn != 0.0, 0.0, 1.0), np.where(turn != 0.0, turn, kappa),
                                 wheel_radius=p.r, pivot_x=px)
        # Wheel speeds are linear in the forward speed for a given curvature; in place, in the rate.
        wheel_speeds = sol_dir.wheel_speeds * np.where(turn != 0.0, 1.0, speed)[:, None]
        return kappa, turn, sol_dir.angles, wheel_speeds, px, sol_dir.wheel_speeds

    @staticmethod
    def _yaw(kin: Kinematics) -> np.ndarray:
        L = kin.level_frame
        return np.arctan2(L[:, 1, 0], L[:, 0, 0])

    # -- stepping ------------------------------------------------------------------------------
    def step(self) -> dict[str, np.ndarray]:
        """Advance every running rover by one time step; returns that step's record."""
        if not self._ready:
            raise RuntimeError("call reset() before step()")
        p, ctrl = self.vehicle, self.ctrl
        run = self.status == RUNNING
        dt = time_step(ctrl, self.speed)
        kin = dataclasses.replace(self.kin, contact_points=self.contact.point)
        xy = contact_xy_level(kin, self.contact.point)
        kappa, turn, angles, wheel_speeds, px, unit_speeds = self._steering(kin, xy, self.speed)
        in_place = turn != 0.0
        f_d = traction_control(ctrl, self.f_d, self.speed, self.time, dt, self.m_t,
                               self.cmd.speed_min, self.cmd.speed_max)
        f_d = np.where(in_place, 0.0, f_d)
        self.f_d = np.where(run, f_d, self.f_d)
        tr = traction(p, ctrl, self.terrain, self.contact, f_d, wheel_speeds, kin)
        a_x, a_vert, _ = linear_accelerations(kin, self.contact, tr.tractive, self.m_t, p.g)
        a_x = np.where(in_place, 0.0, a_x)
        # Power over the step at the mid-step speed (uniform acceleration, assumption 31).
        mid = self.speed + 0.5 * a_x * dt
        wheel_lin = np.where(in_place[:, None], wheel_speeds, unit_speeds * mid[:, None])
        tr = motor_power(tr, p, self.contact, wheel_lin)
        c = self.config
        inertia = self.mass.total_inertia(c.pitch, *c.rocker_absolute().T, *c.bogie_absolute().T, p.d1, p.half_track)
        lat = lateral_slip(p, ctrl, kin, self.contact, tr.tractive, tr.mu, self.m_t, inertia[:, 2, 2], kappa, self.speed)
        new_cfg, new_speed, _ = advance(c, dt, self.speed, a_x, a_vert, kappa, turn, px,
                                          lat.lateral_accel, lat.yaw_accel,
                                          vertical_stiffness(self.contact, self.k_e, p.tire_travel, p.rim_k), self.m_t)
        new_cfg = dataclasses.replace(new_cfg, steering=angles)
        if self.hold_yaw:
            new_cfg = dataclasses.replace(new_cfg, yaw=c.yaw)
        eq = settle(p, self.mass, self.terrain, new_cfg, self.k_e, tr.tractive, tr.mu, tr.resistance,
                    prev_rockers=c.rocker_absolute(), dt=dt, d_p=ctrl.d_p, tol=ctrl.joint_tolerance, active=run,
                    max_change=ctrl.max_joint_rate * dt)
        self.wheel_rate = np.where(run[:, None], wheel_lin / p.r, 0.0)
        self.wheel_angle = self.wheel_angle + self.wheel_rate * np.where(run, dt, 0.0)[:, None]
        self._commit(run, dt, eq, new_speed, tr, lat)
        return self.record(tr, lat)

    def _commit(self, run, dt, eq: Equilibrium, new_speed, tr, lat) -> None:
        """Take the new state for running rovers, update totals and decide events."""
        ctrl = self.ctrl
        old_cfg = self.config
        self.config = _merge(run, eq.config, old_cfg)
        self.kin = _merge(run, eq.kinematics, self.kin)
        self.contact = _merge(run, eq.contact, self.contact)
        self.at_stop = _merge(run, eq.at_stop, self.at_stop)
        xy_old = np.stack([old_cfg.x, old_cfg.y], -1)
        xy_new = np.stack([self.config.x, self.config.y], -1)
        step_dist = np.linalg.norm(xy_new - xy_old, axis=-1)
        dtr = np.where(run, dt, 0.0)
        self.vert_vel = np.where(run, (self.config.z - old_cfg.z) / dt, self.vert_vel)
        self.lat_vel = np.where(run, lat.lateral_accel * dt, self.lat_vel)
        self.yaw_rate_now = np.where(run, np.angle(np.exp(1j * (self.config.yaw - old_cfg.yaw))) / dt, self.yaw_rate_now)
        self.speed = np.where(run, new_speed, self.speed)
        self.time += dtr
        self.last_dt = dtr
        t = self.totals
        t.steps += run
        t.distance += np.where(run, step_dist, 0.0)
        drive = np.where(tr.braking, 0.0, tr.power).sum(-1)
        brake = np.where(tr.braking, tr.power, 0.0).sum(-1)
        t.work_drive += drive * dtr
        t.work_brake += brake * dtr
        roll, pitch, _ = body_rpy(self.config)
        t.max_roll = np.where(run, np.maximum(t.max_roll, np.abs(roll)), t.max_roll)
        t.max_pitch = np.where(run, np.maximum(t.max_pitch, np.abs(pitch)), t.max_pitch)
        fc = self.contact.magnitude
        t.min_normal = np.where(run, np.minimum(t.min_normal, fc.min(-1)), t.min_normal)
        t.max_sinkage = np.where(run, np.maximum(t.max_sinkage, tr.sinkage.max(-1)), t.max_sinkage)
        self.last_traction, self.last_lateral = tr, lat
        # -- events ------------------------------------------------------------------------
        ev = np.zeros(self.B, np.int32)
        lifted = (fc[:, list(LEFT)] <= 0).all(-1) | (fc[:, list(RIGHT)] <= 0).all(-1)
        ev |= np.where(lifted, EVENTS["side_lift"], 0)
        stop = (self.at_stop != 0).any(-1)
        ev |= np.where(stop, EVENTS["stop_hit"], 0)
        t.stop_steps += run & stop
        t.first_stop_time = np.where(run & stop & np.isnan(t.first_stop_time), self.time, t.first_stop_time)
        t.side_lift_steps += run & lifted
        # Not converged: no balance found. Rate limited: the balance lies farther than the
        # joints may move in one step (max_joint_rate dt); it is approached over the next steps.
        limited = run & eq.rate_limited
        nc = run & ~eq.converged & ~eq.rate_limited
        t.not_converged += nc
        t.rate_limited += limited
        ev |= np.where(nc, EVENTS["not_converged"], 0) | np.where(limited, EVENTS["rate_limited"], 0)
        # Tip-over: roll or pitch beyond the limits, or the centre of gravity outside the
        # support polygon for longer than tip_time. A rover pitching onto its front wheels over
        # a step finds support again within a few steps and is not counted. The support test
        # does not ask whether the settle balanced the moments: at a large roll the tires'
        # forces, radial in their tilted wheel planes (tire width neglected, assumption 2),
        # push sideways and can balance a rover whose centre of gravity is already outside
        # its wheels (hill_one_side at 0.2 m: 0.89 rad of roll, 8 mm outside, all six wheels
        # loaded), where real tires would bear on their edges and it would fall over.
        margin = self.stability_margin()
        unsupported = margin < 0.0
        self.unsupported_time = np.where(run & unsupported, self.unsupported_time + dt, 0.0)
        tipped = run & ((np.abs(roll) > ctrl.tip_roll) | (np.abs(pitch) > ctrl.tip_pitch)
                        | (self.unsupported_time > ctrl.tip_time))
        off = run & self.contact.off_map.any(-1)
        c1 = self.contact.point[:, 0, :2]
        arrived = run & (self.cmd.mode == Mode.DESTINATION) & \
            (np.linalg.norm(c1 - self.cmd.goal, axis=-1) < ctrl.arrive_radius)
        # Progress: the rover has advanced (along its heading at the reference point) by more
        # than stall_distance, or turned by 0.05 rad in place. Rocking back and forth against
        # an obstacle is no progress.
        hd = np.stack([np.cos(self.ref_yaw), np.sin(self.ref_yaw)], -1)
        ahead = ((xy_new - self.ref_xy) * hd).sum(-1)
        turned = (self.cmd.mode == Mode.TURN_IN_PLACE) & (np.abs(self.config.yaw - self.ref_yaw) > 0.05)
        # The stall clock runs only while motion is commanded: a rover held still is not stalled.
        wants_motion = (self.cmd.speed_min > 0) | (self.cmd.mode == Mode.TURN_IN_PLACE)
        moved = (ahead > ctrl.stall_distance) | turned | ~wants_motion
        self.ref_xy = np.where(moved[:, None], xy_new, self.ref_xy)
        self.ref_yaw = np.where(moved, self.config.yaw, self.ref_yaw)
        self.ref_time = np.where(moved, self.time, self.ref_time)
        stalled = run & wants_motion & (self.time - self.ref_time > ctrl.stall_time)
        timeout = run & (self.time >= ctrl.max_time)
        ev |= np.where(tipped, EVENTS["tipped"], 0) | np.where(off, EVENTS["off_map"], 0)
        ev |= np.where(arrived, EVENTS["arrived"], 0) | np.where(stalled, EVENTS["stalled"], 0)
        self.events = ev
        status = self.status.copy()
        for mask, code in ((timeout, TIMEOUT), (stalled, STALLED), (arrived, REACHED), (off, OFF_MAP), (tipped, TIPPED)):
            status = np.where(mask, code, status)
        self.status = status.astype(np.int8)

    def stability_margin(self) -> np.ndarray:
        """Distance (m) from the vehicle's centre of gravity, projected along gravity, to the
        nearest edge of its support polygon; negative when outside, i.e. tipping over.

        The polygon joins, on each side, the foremost and rearmost tires in contact (the
        front wheel, or the middle one when the front is lifted, and the rear wheel, or the
        middle one), in the horizontal plane. A side with no tire in contact gives -1.
        """
        kin, fc = self.kin, self.contact.magnitude
        cg = self.mass.centre_of_gravity(kin)
        pts = self.contact.point[..., :2]
        on = fc > 0

        def pick(first, second, third):
            return np.where(on[:, first, None], pts[:, first], np.where(on[:, second, None], pts[:, second], pts[:, third]))

        fl, rl = pick(0, 1, 2), pick(2, 1, 0)
        fr, rr = pick(3, 4, 5), pick(5, 4, 3)
        poly = [fl, rl, rr, fr]  # counter-clockwise seen from above
        P = cg[:, :2]
        d = []
        for a, b in zip(poly, poly[1:] + poly[:1]):
            e = b - a
            ln = np.maximum(np.linalg.norm(e, axis=-1), 1e-9)
            d.append((e[:, 0] * (P[:, 1] - a[:, 1]) - e[:, 1] * (P[:, 0] - a[:, 0])) / ln)
        margin = np.min(np.stack(d, -1), -1)
        no_side = ~on[:, list(LEFT)].any(-1) | ~on[:, list(RIGHT)].any(-1)
        return np.where(no_side, -1.0, margin)

    # -- output --------------------------------------------------------------------------------
    def record(self, tr=None, lat=None) -> dict[str, np.ndarray]:
        """The current state as one step's record (arrays with a leading (B,) axis, SI units)."""
        c = self.config
        roll, pitch, yaw = body_rpy(c)
        tr = tr or self.last_traction
        lat = lat or self.last_lateral
        z6 = np.zeros((self.B, 6))
        x_i = np.einsum("bwi,bi->bw", self.contact.point - self.kin.position[:, None, :], self.kin.level_frame[..., :, 0])
        slip = z6 if lat is None else (lat.lateral_accel[:, None] + lat.yaw_accel[:, None] * x_i) * self.last_dt[:, None]
        return {
            "time": self.time.copy(), "x": c.x.copy(), "y": c.y.copy(), "z": c.z.copy(),
            "roll": roll, "pitch": pitch, "yaw": yaw,
            "level_yaw": c.yaw.copy(), "level_roll": c.roll.copy(), "body_pitch": c.pitch.copy(),
            "speed": self.speed.copy(), "lateral_velocity": self.lat_vel.copy(), "vertical_velocity": self.vert_vel.copy(),
            "yaw_rate": self.yaw_rate_now.copy(),
            "rocker_left": c.rocker.copy(), "rocker_right": -c.rocker, "bogie_left": c.bogie_left.copy(),
            "bogie_right": c.bogie_right.copy(), "steering": c.steering.copy(),
            "normal_force": self.contact.magnitude.copy(), "contact_angle": self.contact.angle.copy(),
            "tractive_force": z6 if tr is None else tr.tractive, "sinkage": z6 if tr is None else tr.sinkage,
            "resistance": z6 if tr is None else tr.resistance,
            "wheel_rate": self.wheel_rate.copy(), "wheel_angle": self.wheel_angle.copy(),
            "slip": slip, "torque": z6 if tr is None else tr.torque, "power": z6 if tr is None else tr.power,
            "distance": self.totals.distance.copy(), "work": self.totals.work_drive.copy(),
            "energy": (self.totals.work_drive + self.totals.work_brake).copy(),
            "events": self.events.copy(), "status": self.status.copy(),
        }

    def summary(self) -> list[dict[str, Any]]:
        """One JSON-ready summary per rover."""
        t = self.totals
        out = []
        gain = self.config.z - self.start_z
        energy = t.work_drive + t.work_brake
        for b in range(self.B):
            eff = float(self.m_t * self.vehicle.g * gain[b] / energy[b]) if energy[b] > 0 and gain[b] > 0 else None
            out.append({
                "outcome": STATUS[int(self.status[b])] if self.status[b] != RUNNING else "running",
                "sim_time_s": float(self.time[b]),
                "distance_m": float(t.distance[b]),
                "work_J": float(t.work_drive[b]),
                "braking_energy_J": float(t.work_brake[b]),
                "energy_J": float(energy[b]),
                "height_gain_m": float(gain[b]),
                "efficiency": eff,
                "max_roll_rad": float(t.max_roll[b]),
                "max_pitch_rad": float(t.max_pitch[b]),
                "min_normal_force_N": float(t.min_normal[b]) if np.isfinite(t.min_normal[b]) else None,
                "max_sinkage_m": float(t.max_sinkage[b]),
                "stop_hits": {"steps": int(t.stop_steps[b]),
                              "first_time_s": None if np.isnan(t.first_stop_time[b]) else float(t.first_stop_time[b])},
                "side_lift_steps": int(t.side_lift_steps[b]),
                "steps": int(t.steps[b]),
                "not_converged_steps": int(t.not_converged[b]),
                "rate_limited_steps": int(t.rate_limited[b]),
            })
        return out

    def run(self, max_time: float | None = None, record: bool = True, progress=None) -> dict[str, np.ndarray]:
        """Step until every rover has finished or ``max_time`` (s) passes; returns the records
        stacked over steps (T, B, ...) when ``record``. ``progress`` is called with the fraction done."""
        limit = self.ctrl.max_time if max_time is None else float(max_time)
        recs = [self.record()] if record else []
        while np.any(self.status == RUNNING):
            running = self.status == RUNNING
            if np.all(self.time[running] >= limit):
                self.status = np.where(running, TIMEOUT, self.status).astype(np.int8)
                break
            rec = self.step()
            if record:
                recs.append(rec)
            if progress is not None:
                progress(float(np.min(np.where(self.status == RUNNING, self.time, limit)) / limit))
        if not record:
            return {}
        return {k: np.stack([r[k] for r in recs]) for k in recs[0]}
