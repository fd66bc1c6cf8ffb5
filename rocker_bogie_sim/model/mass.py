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

import functools
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from .jit import kernel
from .params import VehicleParams

__all__ = [
    "LinkMass",
    "MassProperties",
    "mass_properties",
    "tube_area",
    "parallel_axis",
    "MASS_T",
    "vehicle_inertia",
    "centre_of_gravity",
]

#: The mass properties as the kernels take them (``MassProperties.record``): link masses (kg),
#: centroids in their pivot frames (m) and inertias about those centroids (kg m^2).
MASS_T = np.dtype(
    [
        ("bogie_mass", "f8"),
        ("bogie_cg", "f8", (3,)),
        ("bogie_I", "f8", (3, 3)),
        ("rocker_mass", "f8"),
        ("rocker_cg", "f8", (3,)),
        ("rocker_I", "f8", (3, 3)),
        ("body_mass", "f8"),
        ("body_I", "f8", (3, 3)),
        ("total", "f8"),
    ]
)


def tube_area(s: float, t_s: float) -> float:
    """Cross-section of hollow square stock, Eq. 3.1: A_s = s^2 - (s - 2 t_s)^2, m^2."""
    return s * s - (s - 2.0 * t_s) ** 2


def parallel_axis(mass: float, offset: np.ndarray) -> np.ndarray:
    """Inertia (kg m^2, 3x3) of a point mass at ``offset`` (m) about the origin."""
    d = np.asarray(offset, dtype=float)
    return mass * (np.dot(d, d) * np.eye(3) - np.outer(d, d))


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

    @cached_property
    def record(self) -> np.record:
        """These properties as one ``MASS_T`` record (built once)."""
        rec = np.zeros(1, MASS_T).view(np.recarray)[0]
        rec.bogie_mass, rec.bogie_cg, rec.bogie_I = self.bogie.mass, self.bogie.cg, self.bogie.inertia_cg
        rec.rocker_mass, rec.rocker_cg, rec.rocker_I = (
            self.rocker.mass,
            self.rocker.cg,
            self.rocker.inertia_cg,
        )
        rec.body_mass, rec.body_I, rec.total = self.body.mass, self.body.inertia_cg, self.total
        return rec

    def centre_of_gravity(self, kin) -> np.ndarray:
        """The whole vehicle's centre of gravity (B, 3), m, world frame, from the body centroid
        and the link centroids of a ``Kinematics`` (kernel ``centre_of_gravity``)."""
        pos = np.ascontiguousarray(np.asarray(kin.position, float).reshape(-1, 3))
        bcg = np.ascontiguousarray(np.asarray(kin.bogie_cgs, float).reshape(-1, 2, 3))
        rcg = np.ascontiguousarray(np.asarray(kin.rocker_cgs, float).reshape(-1, 2, 3))
        out = np.empty_like(pos)
        _centres_of_gravity(self.record, pos, bcg, rcg, out)
        return out.reshape(np.shape(kin.position))

    def total_inertia(
        self,
        pitch,
        rocker_abs_left,
        rocker_abs_right,
        bogie_abs_left,
        bogie_abs_right,
        d1: float,
        half_track: float,
    ) -> np.ndarray:
        """Inertia tensor of the whole vehicle about the body centroid, in the level local frame
        (kernel ``vehicle_inertia``). Angles (rad, REP-103 sign) broadcast over a leading
        batch shape; returns (..., 3, 3) kg m^2. The thesis's I_xt, I_yt (yaw) and I_zt
        (pitch) are our [0,0], [2,2] and [1,1]."""
        angles = np.broadcast_arrays(
            *(
                np.asarray(v, float)
                for v in (pitch, rocker_abs_left, rocker_abs_right, bogie_abs_left, bogie_abs_right)
            )
        )
        shape = angles[0].shape
        flat = np.ascontiguousarray(np.stack([a.reshape(-1) for a in angles], -1))
        out = np.empty((flat.shape[0], 3, 3))
        _inertias(self.record, float(d1), float(half_track), flat, out)
        return out.reshape(shape + (3, 3))


@kernel
def _add_link(total, mass, cg_local, inertia_cg, angle, ox, oy, oz):
    """Add a link (mass kg, centroid ``cg_local`` in its pivot frame, centroidal inertia) pitched
    by ``angle`` (rad, about +y) with its pivot at (ox, oy, oz) to ``total`` (3, 3), about the
    origin: the rotated centroidal inertia plus the parallel-axis term (Eq. B.9-B.15)."""
    c, s = np.cos(angle), np.sin(angle)
    # tuples, not arrays: a step calls this five times, and arrays were heap allocations
    R = ((c, 0.0, s), (0.0, 1.0, 0.0), (-s, 0.0, c))
    cg = (ox + c * cg_local[0] + s * cg_local[2], oy + cg_local[1], oz - s * cg_local[0] + c * cg_local[2])
    dd = cg[0] * cg[0] + cg[1] * cg[1] + cg[2] * cg[2]
    for i in range(3):
        for j in range(3):
            rot = 0.0
            for k in range(3):
                for m in range(3):
                    rot += R[i][k] * inertia_cg[k, m] * R[j][m]
            total[i, j] += rot + mass * ((dd if i == j else 0.0) - cg[i] * cg[j])


#: The body's centroid in its own frame (m).
_ORIGIN = np.zeros(3)


@kernel
def vehicle_inertia(mr, d1, half_track, pitch, rl, rr, bl, br, out):
    """Inertia (3, 3, kg m^2) of the whole vehicle about the body centroid in the level frame,
    Appendix B (Eq. B.9-B.16) exactly: each link's centroidal inertia rotated by its absolute
    pitch (rockers ``rl``, ``rr``, bogies ``bl``, ``br``, body ``pitch``; rad), shifted by the
    parallel-axis theorem and summed. ``mr`` is a ``MASS_T`` record."""
    out[:] = 0.0
    for side in range(2):
        y = half_track if side == 0 else -half_track
        r_abs = rl if side == 0 else rr
        b_abs = bl if side == 0 else br
        _add_link(out, mr.rocker_mass, mr.rocker_cg, mr.rocker_I, r_abs, 0.0, y, 0.0)
        _add_link(
            out, mr.bogie_mass, mr.bogie_cg, mr.bogie_I, b_abs, np.cos(r_abs) * d1, y, -np.sin(r_abs) * d1
        )
    _add_link(out, mr.body_mass, _ORIGIN, mr.body_I, pitch, 0.0, 0.0, 0.0)


@kernel
def centre_of_gravity(mr, position, bogie_cgs, rocker_cgs):
    """The whole vehicle's centre of gravity (x, y, z), m: the body centroid ``position`` and the
    link centroids (2, 3) weighted by their masses (``mr``, a ``MASS_T`` record)."""
    out = np.empty(3)
    for i in range(3):
        out[i] = (
            mr.body_mass * position[i]
            + mr.bogie_mass * (bogie_cgs[0, i] + bogie_cgs[1, i])
            + mr.rocker_mass * (rocker_cgs[0, i] + rocker_cgs[1, i])
        ) / mr.total
    return out


@kernel
def _centres_of_gravity(mr, pos, bcg, rcg, out):
    for b in range(pos.shape[0]):
        out[b] = centre_of_gravity(mr, pos[b], bcg[b], rcg[b])


@kernel
def _inertias(mr, d1, half_track, angles, out):
    for b in range(angles.shape[0]):
        a = angles[b]
        vehicle_inertia(mr, d1, half_track, a[0], a[1], a[2], a[3], a[4], out[b])


@functools.lru_cache(maxsize=64)
def mass_properties(p: VehicleParams) -> MassProperties:
    """Link and body mass properties of ``p`` (Eq. 3.1-3.7, B.1-B.8), SI units; computed once
    per vehicle (``VehicleParams`` is frozen and compares by value) and shared: do not modify
    the arrays."""
    a_s = tube_area(p.s, p.t_s)
    m_e = p.rho * p.e * a_s  # Eq. 3.2
    m_ab = p.rho * (p.a + p.b - 2.0 * p.s) * a_s  # Eq. 3.2
    m_d = p.rho * (p.d1 + p.d2 - p.s) * a_s  # Eq. 3.4
    # Wheel assembly: homogeneous cylinder (assumption 7). Axle along y.
    i_w_axle = 0.5 * p.m_w * p.r**2  # Eq. 3.6, I_w
    i_w_diam = p.m_w * (3.0 * p.r**2 + p.w_t**2) / 12.0  # Eq. B.1, I_xw (= I_yw, B.3)
    wheel_i = np.diag([i_w_diam, i_w_axle, i_w_diam])
    # Vertical member e: pitch and roll 1/12 m (e^2 + s^2) (Eq. 3.6, B.1), yaw 1/6 m s^2 (B.3).
    e_i = np.diag([m_e * (p.e**2 + p.s**2) / 12.0, m_e * (p.e**2 + p.s**2) / 12.0, m_e * p.s**2 / 6.0])
    l_ab = p.a + p.b - 2.0 * p.s
    ab_i = np.diag([m_ab * p.s**2 / 6.0, m_ab * (l_ab**2 + p.s**2) / 12.0, m_ab * (l_ab**2 + p.s**2) / 12.0])
    l_d = p.d1 + p.d2 - p.s
    d_i = np.diag([m_d * p.s**2 / 6.0, m_d * (l_d**2 + p.s**2) / 12.0, m_d * (l_d**2 + p.s**2) / 12.0])

    bogie = _combine(
        [
            (p.m_w, (p.a, 0.0, -p.e), wheel_i),
            (p.m_w, (-p.b, 0.0, -p.e), wheel_i),
            (m_e, (p.a - p.s / 2, 0.0, -p.e / 2), e_i),
            (m_e, (-(p.b - p.s / 2), 0.0, -p.e / 2), e_i),
            (m_ab, ((p.a - p.b) / 2, 0.0, -p.s / 2), ab_i),
        ]
    )
    rocker = _combine(
        [
            (p.m_w, (-p.d2, 0.0, -p.e), wheel_i),
            (m_e, (-(p.d2 - p.s / 2), 0.0, -p.e / 2), e_i),
            (m_d, ((p.d1 - p.d2) / 2, 0.0, -p.s / 2), d_i),
        ]
    )
    body = LinkMass(p.m_B, np.zeros(3), _box(p.m_B, p.body_length, p.body_width, p.body_height))
    return MassProperties(
        bogie=bogie, rocker=rocker, body=body, member_e=m_e, member_ab=m_ab, member_d=m_d, wheel=p.m_w
    )
