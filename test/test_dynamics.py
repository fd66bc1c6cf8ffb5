"""Quasi-static dynamics (thesis Ch. III-IV): physical invariants and hand-worked values."""

import dataclasses

import numpy as np
import pytest

from rocker_bogie_sim.errors import ParameterError
from rocker_bogie_sim.model.contact import split_two_contacts
from rocker_bogie_sim.model.kinematics import Configuration
from rocker_bogie_sim.model.params import ControllerParams, load_vehicle
from rocker_bogie_sim.model.simulator import EVENTS, Simulator
from rocker_bogie_sim.model.soils import SAND, SoilSpec
from rocker_bogie_sim.model.terrain import load_terrain, specified_terrain, terrain_from_array
from rocker_bogie_sim.model.traction import time_step, traction_control
from rocker_bogie_sim.model.views import (
    bekker_sinkage_resistance,
    effective_stiffness,
    lobe_credits,
    refine_peaks,
    relaxation_step,
    rim_points,
    settle,
    tire_contact_forces,
    unstable_mode,
)

ROCKY = load_vehicle("rocky3")
PROTO = load_vehicle("rocky3_prototype")


def run(
    terrain,
    *,
    vehicle=ROCKY,
    x=1.5,
    y=2.5,
    yaw=0.0,
    goal=None,
    speed=0.05,
    curvature=0.0,
    max_time=30.0,
    batch=1,
    **ctrl,
):
    sim = Simulator(vehicle, terrain, ControllerParams(max_time=max_time, **ctrl), batch=batch)
    sim.reset(x, y, yaw, goal=goal)
    if goal is None:
        sim.set_command(speed=speed, curvature=curvature)
    rec = sim.run()
    return sim, rec


def tilt(**kw):
    return specified_terrain({"resolution": 0.05, "features": [{"type": "tilt", **kw}]}, name="tilt")


def test_bekker_by_hand_eq_3_17():
    # 3 N on Rocky III's tire: W = 0.6744 lb, D = 4.622 in, b = 0.9843 in (lb, in throughout).
    W = 3.0 / 4.4482216152605
    D, b = 2 * 0.0587 / 0.0254, 0.025 / 0.0254
    y_s_in = (3 * W / (1.9 * np.sqrt(D) * (0.1 + 3.9 * b))) ** 0.625  # Eq. 3.17 with its exponent
    f_r_lb = (3 * W) ** 1.313 / (4.877 * D**0.656 * (0.1 + 3.9 * b) ** 0.3125)  # the printed constants
    y_s, f_r = bekker_sinkage_resistance(3.0, 0.0587, 0.025, (1.1, 0.1, 3.9))
    assert y_s == pytest.approx(y_s_in * 0.0254, rel=1e-9)
    assert y_s == pytest.approx(6.951e-3, rel=1e-3)
    assert f_r == pytest.approx(f_r_lb * 4.4482216152605, rel=2e-3)  # the constants are rounded
    assert f_r == pytest.approx(0.5489, rel=1e-3)
    # Eq. 3.23-3.24: soil spring f_c / y_s in series with the tire.
    k_s = 3.0 / y_s
    assert effective_stiffness(3.0, 0.0587, 0.025, 600.0, (1.1, 0.1, 3.9)) == pytest.approx(
        k_s * 600 / (k_s + 600)
    )
    assert effective_stiffness(3.0, 0.0587, 0.025, 600.0, None) == 600.0


def test_contact_force_from_compression():
    t = tilt(slope_x_deg=10.0)
    centre = np.array([[[2.5, 2.5, float(t.height(2.5, 2.5)) + 0.05]]])
    heading, up = np.array([[[1.0, 0, 0]]]), np.array([[[0, 0, 1.0]]])
    c = tire_contact_forces(t, centre, heading, up, 0.0587, 250.0)
    a = np.radians(10.0)
    depth = 0.0587 - 0.05 * np.cos(a)  # the rim's depth below the plane, normal to it
    assert c.angle[0, 0] == pytest.approx(a, abs=2e-3)  # the contact lies up-slope (Fig. 2.3)
    assert c.magnitude[0, 0] == pytest.approx(250.0 * depth, rel=2e-3)
    assert c.force[0, 0] == pytest.approx(c.magnitude[0, 0] * np.array([-np.sin(a), 0, np.cos(a)]), abs=2e-3)
    assert c.compression_front[0, 0] == 0.0  # one contact, counted once


def test_contact_force_is_continuous_as_a_wheel_presses_into_a_crease():
    # A V-shaped trough on a coarse 0.1 m grid (a concave crease under the wheel); the wheel
    # is lowered 3 cm in 0.1 mm steps. Lipschitz: |dF| <= 10 k |dz| (a pair of contacts each
    # deepening at most |dz| gives about 2 k; a depth that jumps - as the radial cap did at
    # 0.25 grid spacings, 20,000 N/m here - breaks the joint balance's root).
    x = 0.1 * np.arange(21)
    t = terrain_from_array(np.repeat((0.4 * np.abs(x - 1.0))[:, None], 11, 1), 0.1)
    k = 600.0
    zs = np.linspace(0.05, 0.02, 301)
    cen = np.stack([np.full_like(zs, 1.013), np.full_like(zs, 0.5), zs], -1)
    hd = np.broadcast_to([1.0, 0.0, 0.0], cen.shape)
    up = np.broadcast_to([0.0, 0.0, 1.0], cen.shape)
    c = tire_contact_forces(t, cen, hd, up, 0.0587, k)
    assert c.magnitude[0] > 5.0 and np.all(np.diff(c.magnitude) > 0)  # pressed in, harder and harder
    slope = np.linalg.norm(np.diff(c.force, axis=0), axis=-1) / np.abs(np.diff(zs))
    assert slope.max() < 10 * k


def test_contact_force_is_continuous_as_a_wheel_rolls_over_three_lobes():
    # Corrugations 1 mm high, 12 mm apart, pressed 3 mm: the rim touches three or four crests
    # at once. Rolled along 3 cm in 10 um steps, each step changes the force by at most
    # 10 k |dx| (each lobe deepens at most about |dx| times the corrugations' 0.52 slope) plus
    # k times the rim's sag over a sample step, and the contact angle by less than 0.02 rad
    # (measured 0.088 N and 0.0094 rad). Keeping only the two largest lobes made the second
    # contact jump between lobes (0.3 N, 0.12 rad); a peak refined by the best sample's
    # parabola alone, and dropped beyond the sag, moved the angle by 0.027 rad.
    U, r, k = 0.002, 0.0587, 600.0
    X = np.arange(0.0, 1.0 + U / 2, U)[:, None] * np.ones((1, 101))
    t = terrain_from_array(0.001 * np.cos(2 * np.pi * X / 0.012), U)
    xs = np.linspace(0.45, 0.48, 3001)
    cen = np.stack([xs, np.full_like(xs, 0.1), np.full_like(xs, r - 0.002)], -1)
    hd = np.broadcast_to([1.0, 0.0, 0.0], cen.shape)
    up = np.broadcast_to([0.0, 0.0, 1.0], cen.shape)
    c = tire_contact_forces(t, cen, hd, up, r, k)
    beta = np.radians(3.0) * np.arange(-45, 46)
    pts = rim_points(cen[0], hd[0], up[0], r, beta)
    assert len(lobe_credits(t.height(pts[:, 0], pts[:, 1]) - pts[:, 2])) >= 3
    sag = 2 * r * (1 - np.cos(np.radians(3.0)))
    jump = np.linalg.norm(np.diff(c.force, axis=0), axis=-1)
    assert jump.max() < 10 * k * (xs[1] - xs[0]) + k * sag
    assert np.abs(np.diff(c.angle)).max() < 0.02


def test_a_refined_peak_is_continuous_when_the_best_sample_hands_over():
    # An asymmetric peak (a rim meeting a terrain edge: steep on one side, shallow on the other)
    # slid by 1.5 samples either way in 1/1000-sample steps: the best sample hands over three
    # times. The best sample's own parabola jumped there by 0.1 mm (60 mN at 600 N/m); the
    # blend of the two neighbouring vertices moves by less than a micrometre per step, and never
    # rises above the best sample by more than the rim's sag over a sample step.
    r, db = 0.0587, np.radians(3.0)
    beta = db * np.arange(-10, 11)
    shifts = np.linspace(-1.5 * db, 1.5 * db, 3001)
    x = beta[None, :] - shifts[:, None]
    prof = np.where(x < 0, 0.004 + 0.02 * x, 0.004 - 0.002 * x) - 0.05 * x * x
    k = np.argmax(prof, -1)
    sag = 2 * r * (1 - np.cos(db))
    peak, angle = refine_peaks(prof, k, beta, sag)
    assert np.count_nonzero(np.diff(k)) == 3
    assert np.abs(np.diff(peak)).max() < 1e-5
    assert np.all(peak >= prof.max(-1)) and np.all(peak <= prof.max(-1) + sag)
    assert np.abs(np.diff(angle)).max() < 5 * (shifts[1] - shifts[0])
    assert np.abs(angle - shifts).max() < db  # within a sample of the kink (it leans to the shallow side)


def test_lobe_credits_share_a_patch_as_two_contacts_do_and_stay_continuous():
    two = np.array([-1.0, 0.002, 0.005, 0.003, 0.001, 0.002, 0.004, 0.001, -1.0])
    (_, a), (_, b) = lobe_credits(two)
    assert (a, b) == pytest.approx(split_two_contacts(0.005, 0.004, 0.001))
    # Apart (the rim clear of the ground between them), each keeps its own penetration.
    apart = np.array([0.003, 0.001, -0.001, 0.002, -0.002, 0.004, 0.0])
    assert [c for _, c in lobe_credits(apart)] == pytest.approx([0.003, 0.002, 0.004])
    # Three lobes in one patch: as the two smaller swap rank nothing jumps, and together the
    # credits are the patch's total height over its valleys.
    out = []
    for c in (0.003 - 1e-9, 0.003 + 1e-9):
        pen = np.array([-1.0, 0.006, 0.002, 0.003, 0.001, c, 0.0, -1.0])
        cr = lobe_credits(pen)
        assert sum(v for _, v in cr) == pytest.approx(0.006 + 0.003 + c - 0.002 - 0.001)
        out.append([v for _, v in cr])
    assert np.allclose(out[0], out[1], atol=1e-8)


def test_a_wheel_over_a_slot_narrower_than_the_tire_rests_on_both_edges_at_any_depth():
    # Slot 0.08 m wide on a 0.01 m grid, the wheel centred over it and lowered: the two edge
    # contacts carry it symmetrically (lambda = 0), with the same force for a 0.5 and a 1 m deep
    # slot. The thesis's linear tire carries at most about 4.6 N vertically there (then the
    # wheel slides in); with 1 cm of travel and the rim bearing beyond it the force keeps rising.
    r, k = 0.0587, 600.0
    zs = np.linspace(0.04, -0.01, 51)  # wheel centre height above the edges, m
    out = {}
    for depth in (0.5, 1.0):
        x = 0.01 * np.arange(101)
        h = np.where((x > 0.505) & (x < 0.575), -depth, 0.0)  # top edges at 0.50 and 0.58 m
        t = terrain_from_array(np.repeat(h[:, None], 11, 1), 0.01)
        cen = np.stack([np.full_like(zs, 0.54), np.full_like(zs, 0.05), zs], -1)
        hd = np.broadcast_to([1.0, 0.0, 0.0], cen.shape)
        up = np.broadcast_to([0.0, 0.0, 1.0], cen.shape)
        lin = tire_contact_forces(t, cen, hd, up, r, k)
        rim = tire_contact_forces(t, cen, hd, up, r, k, travel=0.01, k_rim=20 * k)
        out[depth] = (lin.force[..., 2], rim.force[..., 2])
        held = lin.magnitude > 0.5
        assert held.sum() > 20 and np.allclose(lin.angle[held], 0.0, atol=1e-6)
    # The slot's walls lean by one cell (1 cm) over its depth, which moves them by a fraction of
    # a millimetre within the tire: the linear tire's forces agree to the rim scan's 3-degree
    # resolution (the stiff rim turns that fraction of a millimetre into newtons).
    assert np.abs(out[0.5][0] - out[1.0][0]).max() < 0.75
    lin_up, rim_up = out[1.0]
    # Hand-worked: both edges at (+/- 0.04, 0) from the axle line; at centre height z the
    # compression is r - sqrt(0.04^2 + z^2), each edge pushing along its radius: vertically
    # 2 k (r - d) z / d, at most 7.55 N (z = 0.018 m), and nothing once the centre is level with
    # the edges. The rim scan finds the largest depth of a rim point, not the corner's, so it
    # keeps some support a little longer.
    d = np.sqrt(0.04**2 + zs**2)
    expect = 2 * k * np.maximum(r - d, 0.0) * np.maximum(zs, 0.0) / d
    assert expect.max() == pytest.approx(7.55, abs=0.01)
    assert lin_up.max() == pytest.approx(expect.max(), rel=0.1)
    assert lin_up[-1] < 0.6 * lin_up.max()  # the linear tire gives way
    assert rim_up[-1] > 3 * lin_up.max()  # the rim does not


def test_the_rim_bears_past_the_tire_travel():
    t = tilt(slope_x_deg=0.0)
    heading, up = np.array([[[1.0, 0, 0]]]), np.array([[[0, 0, 1.0]]])
    for comp, want in ((0.005, 600 * 0.005), (0.015, 600 * 0.015 + 12000 * 0.005)):
        centre = np.array([[[2.5, 2.5, float(t.height(2.5, 2.5)) + 0.0587 - comp]]])
        c = tire_contact_forces(t, centre, heading, up, 0.0587, 600.0, travel=0.01, k_rim=12000.0)
        assert c.magnitude[0, 0] == pytest.approx(want, rel=1e-3)
    with pytest.raises(ParameterError, match="tire_travel"):
        ROCKY.replace(tire_travel=0.07)  # deeper than the tire
    assert ROCKY.replace(tire_travel=0.01).rim_k == 20 * ROCKY.k_w


def test_joints_held_to_their_rate_limit_are_counted_apart_from_failures_to_converge():
    # Up terrain I's 0.1 m ramp the links must turn; at 0.01 rad/s they cannot keep up, so
    # the balance lies beyond reach on many steps: those count as rate limited, not as a
    # failure of the solver. At the default 2 rad/s every step balances.
    counts = {}
    for rate in (0.01, 2.0):
        sim = Simulator(
            ROCKY, load_terrain("terrain_I", height=0.1), ControllerParams(max_joint_rate=rate, max_time=40.0)
        )
        sim.reset(2.0, 2.5, 0.0, goal=(3.6, 2.5))
        rec = sim.run()
        s = sim.summary()[0]
        flagged = int(((rec["events"] & EVENTS["rate_limited"]) != 0).sum())
        counts[rate] = (s["not_converged_steps"], s["rate_limited_steps"], flagged)
    assert counts[2.0] == (0, 0, 0)
    assert counts[0.01][0] == 0 and counts[0.01][1] > 50 and counts[0.01][2] == counts[0.01][1]


@pytest.mark.parametrize("lift", [0.01, 0.02])
def test_a_bogie_on_one_wheel_tips_onto_the_other_and_rests_on_both(lift):
    sim = Simulator(ROCKY, load_terrain("flat"), ControllerParams())
    sim.reset(2.5, 2.5, 0.0)
    rest = sim.config
    # The left bogie turned about its pivot until one wheel is `lift` m clear: it stands on its
    # other wheel alone.
    cfg = dataclasses.replace(rest, bogie_left=rest.bogie_left + lift / ROCKY.d1)
    args = (
        ROCKY,
        sim.mass,
        sim.terrain,
        cfg,
        sim.k_e,
        np.zeros((1, 6)),
        np.full((1, 6), 10.0),
        np.zeros((1, 6)),
    )
    free = settle(*args, tol=0.01)
    assert free.converged[0] and not free.rate_limited[0]
    assert (free.contact.magnitude[0] > 1.0).all()  # all six wheels carry load again
    assert free.config.bogie_left[0] == pytest.approx(rest.bogie_left[0], abs=5e-3)
    # Allowed to turn only 0.01 rad, the bogie turns that far towards landing and is held
    # there by the bound: rate limited, not a failure to converge.
    held = settle(*args, tol=0.01, max_change=0.01)
    assert held.rate_limited[0] and not held.converged[0]
    assert held.config.bogie_left[0] == pytest.approx(cfg.bogie_left[0] - 0.01, abs=1e-9)
    moved = np.array(
        [
            held.config.roll[0] - cfg.roll[0],
            *(held.config.rocker_absolute()[0] - cfg.rocker_absolute()[0]),
            held.config.bogie_left[0] - cfg.bogie_left[0],
            held.config.bogie_right[0] - cfg.bogie_right[0],
        ]
    )
    at_bound = np.isclose(np.abs(moved), 0.01, atol=1e-9)
    assert at_bound[3]
    # Every balance is met, or its unknown is held at the bound with its moment pushing on.
    assert np.all(
        (np.abs(held.residual[0]) < 0.01) | (at_bound & (np.sign(held.residual[0]) == np.sign(moved)))
    )


def test_a_bogie_tipping_on_one_wheel_is_held_at_its_rate_bound_not_left_unsolved():
    # A settle met driving on mars_random (benchmarks/convergence.py, seed 5, step 7): the
    # right bogie stands on its middle wheel, its front wheel just touching a rock face. Its
    # moment is negative at every angle within the step's 0.1 rad box (turning it nose-up
    # lifts the front wheel, turning it down loads the front wheel and the moment grows more
    # negative still), with a maximum of about -0.02 N m near the start: Newton, aiming at where
    # its linearisation vanishes, was drawn to that maximum and stalled there (not converged).
    # The balance lies beyond the box: the bogie is held at the bound with its moment pushing
    # on, every other balance met (rate limited).
    t = load_terrain("mars_random")
    sim = Simulator(ROCKY, t, ControllerParams())
    cfg = Configuration.make(
        x=5.216411268715891,
        y=3.967922982247423,
        z=1.1505968400985098,
        yaw=-0.19056742954177458,
        roll=-0.08092832440064801,
        pitch=-0.2148575826227314,
        rocker=0.11526953163259696,
        bogie_left=-0.33691085082736905,
        bogie_right=-0.1644270042299663,
    )
    cfg = dataclasses.replace(
        cfg,
        **{
            f.name: np.atleast_1d(getattr(cfg, f.name))
            for f in dataclasses.fields(cfg)
            if f.name != "steering"
        },
        steering=np.zeros((1, 6)),
    )
    f_t = np.array(
        [
            [
                0.309354190225978,
                0.2906411076363514,
                0.3380048300354539,
                0.0024161112055649777,
                0.2995726430588834,
                0.3124395490427232,
            ]
        ]
    )
    f_r = np.array(
        [[0.0, 0.0, 0.4989839149295868, 0.0002656560562501006, 1.691828073791904, 0.41529461483306507]]
    )
    mu = np.array([[0.8, 0.8, 0.3, 0.3, 0.3, 0.3]])
    eq = settle(
        ROCKY,
        sim.mass,
        t,
        cfg,
        np.array([244.16551815146818]),
        f_t,
        mu,
        f_r,
        prev_rockers=np.array([[-0.09958805099013446, -0.33012711425532837]]),
        dt=np.array([0.05]),
        d_p=0.001,
        tol=0.01,
        max_change=np.array([0.1]),
    )
    assert eq.rate_limited[0] and not eq.converged[0]
    assert eq.config.bogie_right[0] == pytest.approx(cfg.bogie_right[0] - 0.1, abs=1e-9)
    assert eq.residual[0, 4] < -0.01  # still pushing nose-up at the bound
    assert np.abs(eq.residual[0, :4]).max() < 0.01
    assert eq.contact.magnitude[0, 3] == 0.0 and eq.contact.magnitude[0, 4] > 5.0


def test_a_soft_link_against_a_crevasse_wall_is_followed_to_its_rate_bound():
    # A settle met driving over terrain_VI (the 0.4 m crevasse; ``rocker_bogie drive --terrain
    # terrain_VI --x 2.0 --goal 3.6 2.5``): the left rear wheel pushes on the gap's near wall
    # (contact angle -1.46 rad). The balances' Jacobian has a mode of almost no stiffness
    # (eigenvalue about -0.02 N m/rad: roll, left rocker and left bogie together) with a
    # moment of about 0.1 N m along it, so the balance lies radians away, beyond the step's
    # 0.1 rad box. Newton's step along that mode is radians long and least squares stalled
    # at its smallest residual, 0.13 N m (not converged); the relaxation step follows the
    # mode onto the box: the left rocker is held there with its moment pushing on.
    t = load_terrain("terrain_VI")
    sim = Simulator(ROCKY, t, ControllerParams())
    cfg = Configuration.make(
        x=2.7261493188927917,
        y=2.452435024735284,
        z=0.09179062161206022,
        yaw=-0.08388168826274664,
        roll=-0.044768074158804703,
        pitch=0.1593865213805471,
        rocker=-0.057698034965824194,
        bogie_left=-0.4898902196959233,
        bogie_right=-0.6159664966763345,
    )
    cfg = dataclasses.replace(
        cfg,
        **{
            f.name: np.atleast_1d(getattr(cfg, f.name))
            for f in dataclasses.fields(cfg)
            if f.name != "steering"
        },
        steering=np.zeros((1, 6)),
    )
    f_t = np.array(
        [[0.0, -1.1867367437280532, -0.6493923570964206, 0.0, -1.1867367438203096, -1.1657466307543847]]
    )
    eq = settle(
        ROCKY,
        sim.mass,
        t,
        cfg,
        np.array([251.95224796812954]),
        f_t,
        np.full((1, 6), 0.8),
        np.zeros((1, 6)),
        prev_rockers=np.array([[0.1016884864147229, 0.2170845563463713]]),
        dt=np.array([0.05]),
        d_p=0.001,
        tol=0.01,
        max_change=np.array([0.1]),
    )
    assert eq.rate_limited[0] and not eq.converged[0]
    left_rocker = eq.config.pitch[0] + eq.config.rocker[0]  # level-frame angle
    assert left_rocker == pytest.approx(cfg.pitch[0] + cfg.rocker[0] - 0.1, abs=1e-9)
    assert eq.residual[0, 1] < -0.01  # still turning it down at the bound
    assert np.abs(eq.residual[0, [0, 2, 3, 4]]).max() < 0.01
    assert eq.contact.angle[0, 2] < -1.4  # the rear wheel against the gap's face


def test_relaxation_step_follows_the_moments_where_unstable_and_is_newton_where_stiff():
    # Unstable second mode (J = diag(-4, +1), r = (0.4, 0.1)): shift = 1 + 10 * 0.4 = 5, and
    # du = r / (5 - diag) = (0.4 / 9, 0.1 / 4): each link moves the way its moment turns it.
    du = relaxation_step(np.diag([-4.0, 1.0]), np.array([0.4, 0.1]), np.zeros(2, bool))
    assert du == pytest.approx([0.4 / 9.0, 0.1 / 4.0], rel=1e-6)
    # The second unknown on a bound: it stays, and the first sees shift 10 * 0.4 = 4.
    du = relaxation_step(np.diag([-4.0, 1.0]), np.array([0.4, 0.0]), np.array([False, True]))
    assert du == pytest.approx([0.4 / 8.0, 0.0], rel=1e-6)
    # Stiff and nearly balanced: within 0.1 % of Newton's step -J^-1 r.
    J = np.array([[-40.0, 5.0], [5.0, -30.0]])
    r = np.array([1e-4, -2e-4])
    du = relaxation_step(J, r, np.zeros(2, bool))
    assert du == pytest.approx(-np.linalg.solve(J, r), rel=1e-3)


def test_the_unstable_mode_is_the_top_eigenpair_of_the_free_links():
    # J's symmetric part [[1, 1.5], [1.5, -2]] (J itself not symmetric): eigenvalues
    # (-1 +/- sqrt(9 + 9)) / 2, the top one 1.6213 with eigenvector ~ (1.5, 2.6213) normalised.
    J = np.array([[1.0, 2.0], [1.0, -2.0]])
    top, v = unstable_mode(J, np.zeros(2, bool))
    assert top == pytest.approx((-1 + np.sqrt(18.0)) / 2, rel=1e-12)
    assert abs(v @ np.array([1.5, top - 1.0]) / np.hypot(1.5, top - 1.0)) == pytest.approx(1.0, abs=1e-12)
    # The first unknown bound: decoupled (-1 on its diagonal), so the free second one's -2 and the
    # bound's -1 remain: no unstable mode, and the eigenvector vanishes on the bound unknown.
    top, v = unstable_mode(J, np.array([True, False]))
    assert top == pytest.approx(-1.0) and v[0] == 0.0
    # A stable linkage (negative definite) has no positive eigenvalue.
    assert unstable_mode(-np.eye(3) * 4.0, np.zeros(3, bool))[0] < 0


def test_time_step_shrinks_with_speed():
    ctrl = ControllerParams()
    dt = time_step(ctrl, np.array([0.0, 0.05, 0.07, 0.105, 0.14, 1.0]))
    assert dt == pytest.approx([0.05, 0.05, 0.05, 0.05 * 0.55, 0.005, 0.005])


def test_traction_control_band():
    ctrl = ControllerParams()
    m = 5.0
    f = traction_control(
        ctrl, np.zeros(5), np.array([0.0, 0.055, 0.0, 0.03, 0.2]), np.array([0.5, 5, 5, 5, 5]), 0.05, m
    )
    assert f[0] == pytest.approx(m * 0.05)  # start-up, Eq. 3.12
    assert f[1] == 0.0  # inside the band
    assert f[2] == pytest.approx(m * 0.05 * np.exp(0.05))  # below: grows
    assert 0 < f[3] < f[2]
    assert f[4] < 0  # above: brakes
    again = traction_control(ctrl, f, np.full(5, 0.0), np.full(5, 5.0), 0.05, m)
    assert again[2] == pytest.approx(f[2] * np.exp(0.05))  # and keeps growing while below


def test_flat_rock_speed_settles_in_band_and_forces_carry_the_weight():
    sim, rec = run(load_terrain("flat"), max_time=20.0)
    W = sim.m_t * ROCKY.g
    total = rec["normal_force"][:, 0].sum(-1)
    assert np.all(np.abs(total - W) <= 0.01 * W)  # within 1 % at every step
    t, v = rec["time"][:, 0], rec["speed"][:, 0]
    assert np.all((v[t > 2.0] >= 0.05 - 1e-9) & (v[t > 2.0] <= 0.06 + 1e-9))
    # Energy: on rock the motors only accelerate the rover (Eq. 3.12): work = 1/2 m v^2.
    assert sim.totals.work_drive[0] == pytest.approx(0.5 * sim.m_t * 0.05**2, rel=0.02)
    assert sim.totals.not_converged[0] == 0
    assert rec["x"][-1, 0] == pytest.approx(1.5 + 0.025 + 0.05 * (t[-1] - 1.0), abs=2e-3)


def test_forces_carry_the_weight_when_the_rim_bears():
    # rocky3_prototype sinks 13 mm into its tires at rest (k_e = 252 N/m): with 1 cm of travel
    # the rim (20 k_w) bears on flat ground. The body height's update without vertical
    # velocity (Eq. 4.39) overshot with that stiffness and the vertical forces swung between
    # 1.6 and 60 N (weight 18.4 N); as a Newton step above 2 m_t / dt^2 they stay within 1 %.
    proto = PROTO.replace(tire_travel=0.01)
    sim, rec = run(load_terrain("flat"), vehicle=proto, max_time=15.0)
    W = sim.m_t * proto.g
    total = rec["normal_force"][:, 0].sum(-1)
    assert np.all(np.abs(total - W) <= 0.01 * W)
    assert rec["x"][-1, 0] > 1.5 + 0.5  # and it drives on


def test_moderate_slope_is_climbed_and_work_covers_potential_energy():
    t = tilt(slope_x_deg=10.0)
    sim, rec = run(t, max_time=20.0)
    dz = rec["z"][-1, 0] - rec["z"][0, 0]
    dx = rec["x"][-1, 0] - rec["x"][0, 0]
    assert dx > 0.8 and dz == pytest.approx(dx * np.tan(np.radians(10.0)), rel=0.02)
    pe = sim.m_t * ROCKY.g * dz
    work = sim.totals.work_drive[0] + sim.totals.work_brake[0]
    assert work >= pe
    assert work < 1.3 * pe
    assert sim.status[0] in (0, 4)  # still driving (or out of time), not stalled or tipped


def test_sand_sinkage_and_resistance_match_bekker():
    sand = load_terrain("flat", soil="sand")
    sim, rec = run(sand, max_time=12.0)
    fc = rec["normal_force"][-1, 0]
    # Eq. 3.17 with the thesis's printed constants (lb, in; its sinkage exponent restored, as
    # in test_bekker_by_hand_eq_3_17), at each wheel's load as the simulator had it.
    W = fc / 4.4482216152605
    D, b = 2 * ROCKY.r / 0.0254, ROCKY.w_t / 0.0254
    ys = (3 * W / (1.9 * np.sqrt(D) * (0.1 + 3.9 * b))) ** 0.625 * 0.0254
    fr = (3 * W) ** 1.313 / (4.877 * D**0.656 * (0.1 + 3.9 * b) ** 0.3125) * 4.4482216152605
    assert rec["sinkage"][-1, 0] == pytest.approx(ys, rel=1e-3)
    assert rec["resistance"][-1, 0] == pytest.approx(fr, rel=3e-3)  # the printed constants are rounded
    assert rec["sinkage"][-1, 0].max() == pytest.approx(7.5e-3, abs=1e-3)
    assert fc.sum() == pytest.approx(sim.m_t * ROCKY.g, rel=0.01)  # the loads carry the weight
    # At steady speed the motors supply the rolling resistance: power = sum f_r v (Eq. 3.18-3.19).
    v = rec["speed"][-1, 0]
    assert rec["power"][-1, 0].sum() == pytest.approx(fr.sum() * v, rel=1e-3)
    assert rec["torque"][-1, 0] == pytest.approx(fr * ROCKY.r, rel=1e-3)


def test_efficiency_is_the_potential_energy_over_the_motors_energy_on_every_soil():
    # Sec. 5.2: the work required is m_t g p_2 on every soil, the sand's resistance not counted.
    # Up a 5 degree rock slope and up the same slope in sand (7 degrees of sand is more than its
    # friction and resistance let Rocky III climb): efficiency = m_t g (height gained)
    # / energy, by hand from the run's own totals; the figure with the soil's work adds the
    # rolling-resistance work to the numerator.
    for soil in ("rock", "sand"):
        terrain = specified_terrain(
            {"resolution": 0.05, "soil": soil, "features": [{"type": "tilt", "slope_x_deg": 5.0}]},
            name="tilt",
        )
        sim, _ = run(terrain, max_time=20.0)
        s = sim.summary()[0]
        lift = sim.m_t * ROCKY.g * s["height_gain_m"]
        assert s["height_gain_m"] > 0.01
        assert s["efficiency"] == pytest.approx(lift / s["energy_J"], rel=1e-12)
        assert s["efficiency_with_soil_work"] == pytest.approx(
            (lift + s["resistance_work_J"]) / s["energy_J"], rel=1e-12
        )
        if soil == "rock":
            assert s["resistance_work_J"] == 0.0 and s["efficiency"] == s["efficiency_with_soil_work"]
        else:  # the sand takes most of the energy: a low efficiency, as the thesis's sand figures
            assert s["resistance_work_J"] > lift and s["efficiency"] < 0.5 * s["efficiency_with_soil_work"]


def test_on_flat_sand_the_motors_energy_goes_into_the_soil():
    # Nothing is climbed: the motors' work goes into the soil's rolling resistance and the
    # startup's kinetic energy m v^2 / 2; the thesis's efficiency has nothing to count, the
    # figure with the soil's work is close to 1.
    sim, rec = run(load_terrain("flat", soil="sand"), max_time=30.0)
    s = sim.summary()[0]
    kinetic = 0.5 * sim.m_t * float(rec["speed"][-1, 0]) ** 2
    assert s["resistance_work_J"] > 0.0 and s["efficiency"] is None
    assert s["resistance_work_J"] + kinetic == pytest.approx(s["energy_J"], rel=0.02)
    assert s["efficiency_with_soil_work"] == pytest.approx(1.0, abs=0.03)


def _ramp(deg, mu):
    base = 0.6
    return specified_terrain(
        {
            "resolution": 0.01,
            "features": [
                {"type": "up_ramp", "x": 2.0, "base": base, "height": base * np.tan(np.radians(deg))}
            ],
        },
        name=f"ramp_{deg:g}",
        soils=(SoilSpec("rock", mu, None), SAND),
    )


def _sign_changes(v, floor=1e-4):
    moving = v[np.abs(v) > floor]
    return int(np.sum(np.sign(moving[1:]) != np.sign(moving[:-1])))


def test_a_ramp_steeper_than_friction_allows_is_not_climbed_and_the_rover_comes_to_rest():
    # With every tire on a slope theta the smallest largest ratio of tractive to normal force
    # that holds the rover is tan(theta) at every tire (test_traction). With mu = 0.5 a 30 deg
    # ramp (0.577) cannot be climbed once the rear wheels are on it; a 25 deg one (0.466) can.
    mu = 0.5
    sim, rec = run(_ramp(30.0, mu), max_time=120.0, goal=(4.0, 2.5), stall_time=10.0)
    s = sim.summary()[0]
    assert s["outcome"] == "stalled" and s["traction_limit"] == "friction"
    assert np.tan(np.radians(30.0)) > mu
    x_top = 2.0 + 0.6
    assert sim.contact.point[0, 0, 0] < x_top  # the front wheel never reached the top
    # it rests (no forwards/backwards swing): one roll back from where it lost its grip
    v = rec["speed"][:, 0]
    assert _sign_changes(v) <= 1
    last = rec["time"][:, 0] > rec["time"][-1, 0] - 5.0
    assert np.abs(v[last]).max() < 1e-3
    sim, _ = run(_ramp(25.0, mu), max_time=120.0, goal=(4.0, 2.5), stall_time=10.0)
    assert sim.summary()[0]["outcome"] == "reached" and np.tan(np.radians(25.0)) < mu


@pytest.mark.parametrize("law, height", [("optimal", 0.24), ("thesis", 0.12), ("thesis", 0.3)])
def test_a_rover_stalled_against_a_wall_comes_to_rest_instead_of_rocking(law, height):
    # Walls taller than the law climbs (the optimal law climbs 0.21 m, the thesis's 0.06 m).
    # Held there for a minute: without coming to rest where its traction balances, the rover
    # swings about that point for ever (measured: 46-76 changes of direction in 60 s, 0.08 m/s
    # in the last 5 s); it rolls back and settles within a few (3-6 measured).
    wall = specified_terrain(
        {"resolution": 0.01, "features": [{"type": "step", "x": 2.2, "height": height}]}, name="wall"
    )
    sim, rec = run(wall, x=1.7, max_time=200.0, stall_time=60.0, traction_law=law)
    s = sim.summary()[0]
    assert s["outcome"] == "stalled" and s["traction_limit"] == "friction"
    v = rec["speed"][:, 0]
    assert _sign_changes(v) <= 8
    last = rec["time"][:, 0] > rec["time"][-1, 0] - 5.0
    assert np.abs(v[last]).max() < 1e-6


def test_steep_side_slope_slips_laterally_and_a_gentle_one_does_not():
    steep = specified_terrain(
        {"resolution": 0.05, "soil": "sand", "features": [{"type": "tilt", "slope_y_deg": 25.0, "y0": 2.5}]},
        name="steep",
    )
    sim, rec = run(steep, max_time=10.0)
    assert np.abs(rec["lateral_velocity"][:, 0]).max() > 1e-3
    assert rec["y"][-1, 0] < 2.5 - 0.05  # slid downhill (the slope rises to the left)
    gentle = specified_terrain(
        {"resolution": 0.05, "features": [{"type": "tilt", "slope_y_deg": 10.0, "y0": 2.5}]}, name="gentle"
    )
    sim, rec = run(gentle, max_time=10.0)
    assert np.abs(rec["lateral_velocity"][:, 0]).max() == 0.0  # the tires hold
    assert rec["y"][-1, 0] == pytest.approx(2.5, abs=1e-3)  # (tire compression along the rolled body only)


def test_hill_under_one_side_rolls_the_rover_towards_the_other_side():
    t = load_terrain("hill_one_side", height=0.05)  # left side only
    sim, rec = run(t, max_time=30.0)
    roll = rec["roll"][:, 0]
    # Once all three left wheels are up, the left side is 5 cm higher: roll = atan(0.05 / track).
    assert roll[-1] == pytest.approx(np.arctan2(0.05, ROCKY.track), abs=0.01)
    assert roll.min() > -1e-3  # it only ever rolls left side up (positive roll, REP-103)


def test_prototype_stops_are_hit_where_the_geometry_says():
    step_down = specified_terrain(
        {"resolution": 0.01, "features": [{"type": "step", "x": 2.5, "height": -0.1}]}, name="step_down"
    )
    sim, rec = run(step_down, vehicle=PROTO, x=2.16, max_time=5.0)
    bogie = rec["bogie_left"][:, 0]
    assert bogie.max() == pytest.approx(PROTO.stop_max, abs=1e-12)  # reached, never passed
    hit = np.argmax(bogie >= PROTO.stop_max - 1e-12)
    assert rec["events"][hit, 0] & EVENTS["stop_hit"]
    front_x = rec["x"][hit, 0] + PROTO.d1 + PROTO.a
    assert 2.5 < front_x < 2.5 + 2 * PROTO.r  # the front wheel is going over the edge
    # The stop engages while the front wheel still bears on the edge behind its axle (its
    # contact nearly level with the axle, far round the rim), before it reaches the ground
    # 0.1 m below: (a + b) sin(0.23) = 0.058 m of bogie travel lowers it less than that.
    assert rec["contact_angle"][hit, 0, 0] < -1.0 and rec["normal_force"][hit, 0, 0] > 0.5
    # Without stops (+/- 1 rad) the same drive takes the bogie past 0.23 rad.
    sim2, rec2 = run(step_down, vehicle=ROCKY, x=2.16, max_time=5.0)
    assert rec2["bogie_left"][:, 0].max() > PROTO.stop_max


def test_batch_equals_single_runs():
    t = load_terrain("terrain_I")
    xs, ys = np.array([2.0, 2.1, 1.9]), np.array([2.5, 2.3, 2.6])
    batch = Simulator(ROCKY, t, ControllerParams(max_time=8.0), batch=3)
    batch.reset(xs, ys, 0.0)
    batch.set_command(speed=0.05, curvature=np.array([0.0, 0.2, -0.1]))
    rb = batch.run()
    for k in range(3):
        one = Simulator(ROCKY, t, ControllerParams(max_time=8.0), batch=1)
        one.reset(xs[k], ys[k], 0.0)
        one.set_command(speed=0.05, curvature=[0.0, 0.2, -0.1][k])
        r1 = one.run()
        n = len(r1["time"])
        for key in ("x", "y", "z", "yaw", "bogie_left", "rocker_left", "speed"):
            assert np.allclose(rb[key][:n, k], r1[key][:, 0], atol=1e-9), key


def test_finished_rovers_stop_changing_while_others_go_on():
    t = load_terrain("flat")
    sim = Simulator(ROCKY, t, ControllerParams(max_time=20.0), batch=2)
    sim.reset([3.4, 1.5], [2.5, 2.5], 0.0, goal=[(3.8, 2.6), (4.0, 2.6)])
    rec = sim.run()
    first = np.argmax(rec["status"][:, 0] != 0)
    assert sim.summary()[0]["outcome"] == "reached"
    assert np.all(rec["x"][first:, 0] == rec["x"][first, 0])
    assert rec["x"][-1, 1] > rec["x"][first, 1]


def test_arrival_within_a_tenth_of_a_metre():
    sim, rec = run(load_terrain("flat"), goal=(3.0, 2.3), max_time=60.0)
    assert sim.summary()[0]["outcome"] == "reached"
    c1 = sim.contact.point[0, 0, :2]
    assert np.linalg.norm(c1 - np.array([3.0, 2.3])) < 0.1


def test_turning_in_place():
    sim = Simulator(ROCKY, load_terrain("flat"), ControllerParams(max_time=5.0), batch=1)
    sim.reset(2.5, 2.5, 0.0)
    sim.set_command(speed=0.0, yaw_rate=0.2)
    rec = sim.run()
    assert rec["yaw"][-1, 0] == pytest.approx(0.2 * rec["time"][-1, 0], abs=1e-6)
    assert rec["x"][-1, 0] == pytest.approx(2.5, abs=1e-9) and rec["y"][-1, 0] == pytest.approx(2.5, abs=1e-9)


def test_leaving_the_map_ends_the_run():
    sim, rec = run(load_terrain("flat"), x=4.3, max_time=30.0)
    assert sim.summary()[0]["outcome"] == "off_map"


def test_bad_commands_are_refused():
    sim = Simulator(ROCKY, load_terrain("flat"), batch=1)
    sim.reset(1.5, 2.5, 0.0)
    with pytest.raises(ParameterError, match="'speed'"):
        sim.set_command(speed=float("nan"))
    with pytest.raises(ParameterError, match="'speed'"):
        sim.set_command(speed=-0.1)
    with pytest.raises(ParameterError, match="'goal'"):
        sim.set_destination((9.0, 2.0))
    with pytest.raises(ParameterError, match="one steering goal"):
        sim.set_command(curvature=0.1, yaw_rate=0.1)
    with pytest.raises(ParameterError, match="'batch'"):
        Simulator(ROCKY, load_terrain("flat"), batch=0)
    with pytest.raises(ParameterError, match="'dt'"):
        ControllerParams(dt=0.0)
