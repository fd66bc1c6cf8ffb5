"""Masses, centres of gravity and inertias of the links and the whole vehicle.

Thesis Sec. 3.1 (Eq. 3.1-3.7) and Appendix B (Eq. B.1-B.16). Each link is built from the
components the thesis names, placed as Appendix B places them (REP-103 link frame: origin at
the link's pivot, x forward, y left = the pivot axis, z up; thesis y is our z, thesis z our y):

* bogie (thesis "rocker", Fig. 3.1): two wheel assemblies (solid cylinders r x w_t) at
  (a, -e) and (-b, -e); two vertical members of length e centred at (a - s/2, -e/2) and
  (-(b - s/2), -e/2); a horizontal member of length a + b - 2s centred at ((a - b)/2, -s/2).
* rocker (thesis "beam", Fig. 3.2): one wheel at (-d2, -e); a vertical member centred at
  (-(d2 - s/2), -e/2); a horizontal member of length d1 + d2 - s centred at ((d1 - d2)/2, -s/2).
* body: a homogeneous box l x w x h at the centroid (Eq. 3.7).

Every component's inertia about its own centroid is the thesis's (Eq. 3.6, B.1, B.3, B.6,
B.7). Where the printed equations slip (Eq. 3.3 puts x_cg at zero although a != b, Eq. 3.5
is garbled, Eq. 3.6 uses (a - b)^2 and (d1 - d2)^2 where the centroid offsets are half of
that, and Eq. B.10 applies the parallel-axis shift from the pivot instead of from the
centroid) we sum the same components exactly: masses and centroids by their moments, and
inertia tensors by the parallel-axis theorem from each component's own centroid. The total
inertia (Eq. B.16) is then exact for the configuration, products of inertia included; the
thesis's diagonal terms are its diagonal.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .params import VehicleParams

__all__ = ["LinkMass", "MassProperties", "mass_properties", "tube_area", "parallel_axis", "rot_y"]


def tube_area(s: float, t_s: float) -> float:
    """Cross-section of hollow square stock, Eq. 3.1: A_s = s^2 - (s - 2 t_s)^2, m^2."""
    return s * s - (s - 2.0 * t_s) ** 2


def parallel_axis(mass: float, offset: np.ndarray) -> np.ndarray:
    """Inertia (kg m^2, 3x3) of a point mass at ``offset`` (m) about the origin."""
    d = np.asarray(offset, dtype=float)
    return mass * (np.dot(d, d) * np.eye(3) - np.outer(d, d))


def rot_y(angle: np.ndarray) -> np.ndarray:
    """Rotation about +y (REP-103 pitch, positive = nose down), shape (..., 3, 3)."""
    a = np.asarray(angle, float)
    c, s = np.cos(a), np.sin(a)
    R = np.zeros(a.shape + (3, 3))  # filled in place: np.stack's overhead dominated small batches
    R[..., 0, 0] = c
    R[..., 0, 2] = s
    R[..., 1, 1] = 1.0
    R[..., 2, 0] = -s
    R[..., 2, 2] = c
    return R


@dataclass(frozen=True)
class LinkMass:
    """One rigid link: mass (kg), centroid in its pivot frame (m), inertia about that centroid."""

    mass: float
    cg: np.ndarray  # (3,)
    inertia_cg: np.ndarray  # (3, 3), kg m^2, link frame axes

    @property
    def inertia_pivot(self) -> np.ndarray:
        """Inertia about the link's pivot (thesis I_12, I_L about the pivot axis = [1, 1])."""
        return self.inertia_cg + parallel_axis(self.mass, self.cg)


def _combine(parts: list[tuple[float, tuple[float, float, float], np.ndarray]]) -> LinkMass:
    masses = np.array([m for m, _, _ in parts])
    cgs = np.array([c for _, c, _ in parts], dtype=float)
    total = float(masses.sum())
    cg = (masses[:, None] * cgs).sum(0) / total
    inertia = np.zeros((3, 3))
    for m, c, i_own in parts:
        inertia += i_own + parallel_axis(m, np.asarray(c) - cg)
    return LinkMass(total, cg, inertia)


def _box(mass: float, lx: float, ly: float, lz: float) -> np.ndarray:
    return mass / 12.0 * np.diag([ly * ly + lz * lz, lx * lx + lz * lz, lx * lx + ly * ly])


@dataclass(frozen=True)
class MassProperties:
    """Mass properties of a vehicle, computed once from its parameters (Sec. 3.1, App. B)."""

    bogie: LinkMass  # thesis m_12 and its inertia
    rocker: LinkMass  # thesis m_L (without the bogie hanging on it)
    body: LinkMass
    member_e: float  # kg, thesis m_e (Eq. 3.2)
    member_ab: float  # kg, thesis m_ab
    member_d: float  # kg, thesis m_d (Eq. 3.4)
    wheel: float  # kg, thesis m_w

    @property
    def total(self) -> float:
        """m_t = m_B + 2 (m_12 + m_L), kg."""
        return self.body.mass + 2.0 * (self.bogie.mass + self.rocker.mass)

    def weight(self, g: float) -> float:
        """m_t g, N."""
        return self.total * g

    def centre_of_gravity(self, kin) -> np.ndarray:
        """The whole vehicle's centre of gravity (B, 3), m, world frame, from the body centroid
        and the link centroids of a ``Kinematics``."""
        return (self.body.mass * kin.position + self.bogie.mass * kin.bogie_cgs.sum(1)
                + self.rocker.mass * kin.rocker_cgs.sum(1)) / self.total

    def total_inertia(self, pitch, rocker_abs_left, rocker_abs_right, bogie_abs_left,
                      bogie_abs_right, d1: float, half_track: float) -> np.ndarray:
        """Inertia tensor of the whole vehicle about the body centroid, in the level local frame.

        Appendix B (Eq. B.9-B.16) exactly: each link's centroidal inertia is rotated by the
        link's absolute pitch angle (rad, REP-103 sign), shifted to the centroid by the
        parallel-axis theorem, and summed with the body's (rotated by the body pitch, Eq.
        B.15). Angles broadcast over a leading batch shape; returns (..., 3, 3) kg m^2.
        The thesis's I_xt, I_yt (yaw) and I_zt (pitch) are our [0,0], [2,2] and [1,1].
        """
        angles = np.broadcast_arrays(*(np.asarray(v, float) for v in
                                       (pitch, rocker_abs_left, rocker_abs_right,
                                        bogie_abs_left, bogie_abs_right)))
        pitch, rl, rr, bl, br = angles
        total = np.zeros(pitch.shape + (3, 3))

        def add(link: LinkMass, angle, origin):
            nonlocal total
            rot = rot_y(angle)
            cg = origin + np.einsum("...ij,j->...i", rot, link.cg)
            inertia = rot @ link.inertia_cg @ np.swapaxes(rot, -1, -2)
            dd = np.einsum("...i,...i->...", cg, cg)[..., None, None]
            total = total + inertia + link.mass * (dd * np.eye(3) - cg[..., :, None] * cg[..., None, :])

        for side, r_abs, b_abs in ((1.0, rl, bl), (-1.0, rr, br)):
            pivot = np.zeros(pitch.shape + (3,))
            pivot[..., 1] = side * half_track
            add(self.rocker, r_abs, pivot)
            bogie_pivot = pivot + np.einsum("...ij,j->...i", rot_y(r_abs), np.array([d1, 0.0, 0.0]))
            add(self.bogie, b_abs, bogie_pivot)
        add(self.body, pitch, np.zeros(pitch.shape + (3,)))
        return total


def mass_properties(p: VehicleParams) -> MassProperties:
    """Link and body mass properties of ``p`` (Eq. 3.1-3.7, B.1-B.8), SI units."""
    a_s = tube_area(p.s, p.t_s)
    m_e = p.rho * p.e * a_s  # Eq. 3.2
    m_ab = p.rho * (p.a + p.b - 2.0 * p.s) * a_s  # Eq. 3.2
    m_d = p.rho * (p.d1 + p.d2 - p.s) * a_s  # Eq. 3.4
    # Wheel assembly: homogeneous cylinder (assumption 7). Axle along y.
    i_w_axle = 0.5 * p.m_w * p.r ** 2  # Eq. 3.6, I_w
    i_w_diam = p.m_w * (3.0 * p.r ** 2 + p.w_t ** 2) / 12.0  # Eq. B.1, I_xw (= I_yw, B.3)
    wheel_i = np.diag([i_w_diam, i_w_axle, i_w_diam])
    # Vertical member e: pitch and roll 1/12 m (e^2 + s^2) (Eq. 3.6, B.1), yaw 1/6 m s^2 (B.3).
    e_i = np.diag([m_e * (p.e ** 2 + p.s ** 2) / 12.0, m_e * (p.e ** 2 + p.s ** 2) / 12.0, m_e * p.s ** 2 / 6.0])
    l_ab = p.a + p.b - 2.0 * p.s
    ab_i = np.diag([m_ab * p.s ** 2 / 6.0, m_ab * (l_ab ** 2 + p.s ** 2) / 12.0, m_ab * (l_ab ** 2 + p.s ** 2) / 12.0])
    l_d = p.d1 + p.d2 - p.s
    d_i = np.diag([m_d * p.s ** 2 / 6.0, m_d * (l_d ** 2 + p.s ** 2) / 12.0, m_d * (l_d ** 2 + p.s ** 2) / 12.0])

    bogie = _combine([
        (p.m_w, (p.a, 0.0, -p.e), wheel_i),
        (p.m_w, (-p.b, 0.0, -p.e), wheel_i),
        (m_e, (p.a - p.s / 2, 0.0, -p.e / 2), e_i),
        (m_e, (-(p.b - p.s / 2), 0.0, -p.e / 2), e_i),
        (m_ab, ((p.a - p.b) / 2, 0.0, -p.s / 2), ab_i),
    ])
    rocker = _combine([
        (p.m_w, (-p.d2, 0.0, -p.e), wheel_i),
        (m_e, (-(p.d2 - p.s / 2), 0.0, -p.e / 2), e_i),
        (m_d, ((p.d1 - p.d2) / 2, 0.0, -p.s / 2), d_i),
    ])
    body = LinkMass(p.m_B, np.zeros(3), _box(p.m_B, p.body_length, p.body_width, p.body_height))
    return MassProperties(bogie=bogie, rocker=rocker, body=body, member_e=m_e,
                          member_ab=m_ab, member_d=m_d, wheel=p.m_w)
