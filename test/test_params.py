"""Vehicle parameters and mass properties: presets, validation, hand-worked masses (Eq. 3.1-3.7)."""

import math

import numpy as np
import pytest

from rocker_bogie_sim.errors import ConfigError, ParameterError
from rocker_bogie_sim.model.mass import mass_properties, tube_area
from rocker_bogie_sim.model.params import load_vehicle, vehicle_presets


def test_presets_exist_and_match_table_5_2():
    assert {"rocky3", "chottiner_1992_recommended", "rocky3_prototype"} <= set(vehicle_presets())
    p = load_vehicle("rocky3")
    assert (p.a, p.b, p.e, p.d1, p.d2) == (0.159, 0.0953, 0.0937, 0.124, 0.200)
    assert (p.track, p.body_length, p.body_height, p.r, p.w_t, p.g) == (0.25, 0.20, 0.05, 0.0587, 0.025, 3.68)
    assert (p.m_B, p.rho, p.s, p.t_s, p.m_w, p.k_w) == (2.0, 2710.0, 0.0254, 0.00317, 0.3, 600.0)
    assert (p.stop_min, p.stop_max) == (-1.0, 1.0)


def test_recommended_design_is_table_5_3_on_top_of_rocky3():
    p, q = load_vehicle("rocky3"), load_vehicle("chottiner_1992_recommended")
    assert (q.b, q.d1, q.d2, q.e, q.w_t, q.track, q.stop_min, q.stop_max) == (
        0.120,
        0.150,
        0.174,
        0.085,
        0.075,
        0.40,
        -0.5,
        0.5,
    )
    assert (q.a, q.r, q.m_B, q.m_w, q.g) == (p.a, p.r, p.m_B, p.m_w, p.g)
    assert q.name == "chottiner_1992_recommended"


def test_mass_properties_by_hand():
    p = load_vehicle("rocky3")
    m = mass_properties(p)
    a_s = 0.0254**2 - (0.0254 - 2 * 0.00317) ** 2  # Eq. 3.1
    assert tube_area(p.s, p.t_s) == pytest.approx(a_s)
    m_e = 2710 * 0.0937 * a_s
    m_ab = 2710 * (0.159 + 0.0953 - 2 * 0.0254) * a_s
    m_d = 2710 * (0.124 + 0.200 - 0.0254) * a_s
    assert (
        m.member_e == pytest.approx(m_e)
        and m.member_ab == pytest.approx(m_ab)
        and m.member_d == pytest.approx(m_d)
    )
    m12 = 2 * 0.3 + 2 * m_e + m_ab  # Eq. 3.2
    mL = 0.3 + m_e + m_d  # Eq. 3.4
    assert m.bogie.mass == pytest.approx(m12)
    assert m.rocker.mass == pytest.approx(mL)
    assert m.total == pytest.approx(2.0 + 2 * (m12 + mL))
    assert m.total == pytest.approx(4.9965, abs=1e-4)  # "under 5 kg", Sec. 1.4
    # Bogie centroid from its components (Appendix B layout).
    a, b, e, s = p.a, p.b, p.e, p.s
    x_cg = (0.3 * a - 0.3 * b + m_e * (a - s / 2) - m_e * (b - s / 2) + m_ab * (a - b) / 2) / m12
    z_cg = (0.3 * 2 * -e + m_e * 2 * -e / 2 + m_ab * -s / 2) / m12
    assert m.bogie.cg == pytest.approx([x_cg, 0.0, z_cg])
    # Body box, Eq. 3.7 (thesis x roll, y yaw, z pitch -> ours x, z, y).
    w, length, h = p.body_width, p.body_length, p.body_height
    assert np.diag(m.body.inertia_cg) == pytest.approx(
        [
            2.0 / 12 * (w * w + h * h),
            2.0 / 12 * (h * h + length * length),
            2.0 / 12 * (w * w + length * length),
        ]
    )
    # Wheel about its axle, Eq. 3.6: I_w = m r^2 / 2 is part of the bogie's pitch inertia about its pivot.
    i_pitch_pivot = m.bogie.inertia_pivot[1, 1]
    i_w = 0.5 * 0.3 * p.r**2
    expected = (
        2 * i_w
        + 0.3 * (2 * e * e + a * a + b * b)
        + 2 * m_e * (e * e + s * s) / 12
        + m_e * ((a - s / 2) ** 2 + (b - s / 2) ** 2 + 2 * (e / 2) ** 2)
        + m_ab * ((a + b - 2 * s) ** 2 + s * s) / 12
        + m_ab * (((a - b) / 2) ** 2 + (s / 2) ** 2)
    )
    assert i_pitch_pivot == pytest.approx(expected)


def test_total_inertia_at_zero_angles_is_symmetric_and_positive():
    p = load_vehicle("rocky3")
    m = mass_properties(p)
    inertia = m.total_inertia(0.0, 0.0, 0.0, 0.0, 0.0, p.d1, p.half_track)
    assert inertia.shape == (3, 3)
    assert np.allclose(inertia, inertia.T)
    assert np.all(np.linalg.eigvalsh(inertia) > 0)
    # Left-right symmetry: no xy or yz product of inertia.
    assert abs(inertia[0, 1]) < 1e-12 and abs(inertia[1, 2]) < 1e-12
    # Batched: a leading axis of angles.
    Ib = m.total_inertia(
        np.zeros(4), np.linspace(-0.1, 0.1, 4), np.zeros(4), np.zeros(4), np.zeros(4), p.d1, p.half_track
    )
    assert Ib.shape == (4, 3, 3)


def test_overrides_and_base(tmp_path):
    p = load_vehicle("rocky3", {"b": 0.12, "stop_min": -0.3})
    assert p.b == 0.12 and p.stop_min == -0.3
    f = tmp_path / "v.yaml"
    f.write_text("base: rocky3\nname: wide\ntrack: 0.5\nbody_width: 0.5\n")
    q = load_vehicle(str(f))
    assert q.name == "wide" and q.track == 0.5 and q.a == 0.159


@pytest.mark.parametrize(
    "field, value, words",
    [
        ("b", float("nan"), "finite"),
        ("r", -0.05, "(0, 5]"),
        ("m_B", 0.0, "(0, 10000]"),
        ("stop_max", 2.0, "[0, 1.5708]"),
        ("stop_min", 0.1, "[-1.5708, 0]"),
        ("steering", "tank", "six_wheel"),
        ("t_s", 0.02, "s/2"),
        ("w_t", 0.3, "track"),
        ("a", "wide", "a number"),
        ("m_B", True, "not true or false"),  # YAML's true is no mass of 1 kg
    ],
)
def test_bad_values_name_the_field(field, value, words):
    with pytest.raises(ParameterError) as exc:
        load_vehicle("rocky3", {field: value})
    assert exc.value.field == field
    assert f"'{field}'" in str(exc.value) and words in str(exc.value)


def test_unknown_key_and_missing_key(tmp_path):
    with pytest.raises(ParameterError, match="'wheelbase'.*unknown vehicle parameter"):
        load_vehicle("rocky3", {"wheelbase": 1.0})
    f = tmp_path / "partial.yaml"
    f.write_text("a: 0.2\n")
    with pytest.raises(ParameterError, match="missing"):
        load_vehicle(str(f))


def test_malformed_and_missing_files(tmp_path):
    f = tmp_path / "bad.yaml"
    f.write_text("a: [0.2\nb: 0.1\n")
    with pytest.raises(ConfigError, match="malformed YAML"):
        load_vehicle(str(f))
    g = tmp_path / "list.yaml"
    g.write_text("- 1\n- 2\n")
    with pytest.raises(ConfigError, match="mapping"):
        load_vehicle(str(g))
    with pytest.raises(ConfigError, match="unknown vehicle 'nope'"):
        load_vehicle("nope")


def test_wheels_may_not_overlap():
    with pytest.raises(ParameterError, match="overlap"):
        load_vehicle("rocky3", {"r": 0.15})
    assert math.isclose(load_vehicle("rocky3").min_axle_spacing, 0.2287, abs_tol=1e-9)
