"""Terrain: triangle-plane interpolation (Eq. 2.2-2.4), slopes, soils, Eq. 2.1, features, files."""

import numpy as np
import pytest

from rocker_bogie_sim.errors import TerrainError
from rocker_bogie_sim.model.terrain import (
    Terrain,
    height_map_from_file,
    load_terrain,
    random_terrain,
    specified_terrain,
    terrain_from_array,
    terrain_presets,
)


def plane_terrain(gx=0.3, gy=-0.2, c=1.0, n=(21, 17), res=0.1, origin=(-1.0, 0.5)):
    X = origin[0] + res * np.arange(n[0])[:, None]
    Y = origin[1] + res * np.arange(n[1])[None, :]
    return terrain_from_array(c + gx * X + gy * Y, res, origin=origin)


def test_interpolation_is_exact_on_planes():
    t = plane_terrain()
    rng = np.random.default_rng(1)
    x0, x1, y0, y1 = t.bounds
    x, y = rng.uniform(x0, x1, 500), rng.uniform(y0, y1, 500)
    assert np.allclose(t.height(x, y), 1.0 + 0.3 * x - 0.2 * y, atol=1e-12)
    gx, gy = t.gradient(x, y)
    assert np.allclose(gx, 0.3) and np.allclose(gy, -0.2)
    n = t.normal(x, y)
    assert np.allclose(n, np.array([-0.3, 0.2, 1.0]) / np.sqrt(1.13))
    # Slope along a heading: atan of the directional derivative; uphill positive (Fig. 2.3).
    assert np.allclose(t.slope_along(x, y, 0.0), np.arctan(0.3))
    assert np.allclose(t.slope_along(x, y, np.pi), -np.arctan(0.3))
    assert np.allclose(t.slope_along(x, y, np.pi / 2), np.arctan(-0.2))
    hd = np.pi / 3
    assert np.allclose(t.slope_along(x, y, hd), np.arctan(0.3 * np.cos(hd) - 0.2 * np.sin(hd)))


def test_depth_scale_n_z_is_exact_on_planes_and_continuous_across_creases():
    t = plane_terrain()
    rng = np.random.default_rng(2)
    x0, x1, y0, y1 = t.bounds
    x, y = rng.uniform(x0, x1, 500), rng.uniform(y0, y1, 500)
    z, nz = t.height_and_slope(x, y)
    assert np.allclose(z, 1.0 + 0.3 * x - 0.2 * y, atol=1e-12)
    assert np.allclose(nz, 1.0 / np.sqrt(1.13), atol=1e-12)
    # A bumpy map: the triangle planes' n_z jumps at each crease; the depth scale does not.
    r = load_terrain("mars_random")
    ox, oy, res = r.origin[0], r.origin[1], r.resolution
    eps = 1e-9
    xs = ox + 50 * res + np.array([-eps, eps])  # across the grid line between cells 49 and 50
    ys = np.full(2, oy + 47.3 * res)
    _, n_cross = r.height_and_slope(xs, ys)
    planes = r.normal(xs, ys)[..., 2]
    assert abs(planes[0] - planes[1]) > 1e-4  # the crease is real
    assert abs(n_cross[0] - n_cross[1]) < 1e-6
    # and across a cell's diagonal (u = v): (u, v) = (0.4 + eps, 0.4 - eps) and the reverse
    d = np.array([eps, -eps]) / res
    _, n_diag = r.height_and_slope(ox + (60.4 + d) * res, oy + (52.4 - d) * res)
    diag_planes = r.normal(ox + (60.4 + d) * res, oy + (52.4 - d) * res)[..., 2]
    assert abs(diag_planes[0] - diag_planes[1]) > 1e-4
    assert abs(n_diag[0] - n_diag[1]) < 1e-6
    assert np.all((n_cross > 0) & (n_cross <= 1))


def test_the_depth_scale_on_flat_ground_beside_a_cliff_does_not_depend_on_the_cliff():
    # Flat ground at 0, a vertical drop over one 0.01 m cell to -D, flat again: on the flat
    # cells n_z is 1 right up to the edge nodes whatever D is (the slope limiter keeps the
    # cliff out of them; a central difference gave the edge node n_z ~ U / (2 D)).
    for depth in (0.1, 0.5, 1.0):
        h = np.where(np.arange(61) < 30, 0.0, -depth)
        t = terrain_from_array(np.repeat(h[:, None], 5, 1), 0.01)
        x = 0.01 * np.array([28.2, 28.7, 29.0, 30.0, 30.4, 31.5])  # flat top, edge, flat bottom
        z, nz = t.height_and_slope(x, np.full(6, 0.02))
        assert np.allclose(nz, 1.0, atol=1e-12) and np.allclose(z, [0, 0, 0, -depth, -depth, -depth])


def test_triangles_hit_the_nodes_and_match_eq_2_4():
    rng = np.random.default_rng(2)
    h = rng.uniform(0, 1, (5, 6))
    t = terrain_from_array(h, 0.5)
    X, Y = t.node_xy()
    assert np.allclose(t.height(X, Y), h)
    # A point in the lower triangle (u >= v) of cell (1, 2): plane through a, b, c by Eq. 2.3-2.4.
    u, v = 0.7, 0.2
    x, y = (1 + u) * 0.5, (2 + v) * 0.5
    pa = np.array([0.5, 1.0, h[1, 2]])
    pb = np.array([1.0, 1.0, h[2, 2]])
    pc = np.array([1.0, 1.5, h[2, 3]])
    nrm = np.cross(pb - pa, pc - pa)
    z = pa[2] - (nrm[0] * (x - pa[0]) + nrm[1] * (y - pa[1])) / nrm[2]
    assert t.height(x, y) == pytest.approx(z)
    # Continuous across the diagonal and across cell edges.
    s = np.linspace(0, 1, 11)
    assert np.allclose(
        t.height(0.5 + 0.5 * s, 1.0 + 0.5 * s),
        t.height(0.5 + 0.5 * s - 1e-12, 1.0 + 0.5 * s + 1e-12),
        atol=1e-9,
    )


def test_off_map_is_nan_and_require_on_map_names_the_point():
    t = plane_terrain()
    assert np.isnan(t.height(-5.0, 1.0)) and np.isnan(t.gradient(0.0, 100.0)[0])
    assert t.soil_at(-5.0, 1.0) == -1
    assert t.contains(t.bounds[1], t.bounds[3])  # the far corner is on the map
    with pytest.raises(TerrainError, match=r"\(-5.000, 1.000\) m is off the map"):
        t.require_on_map([0.0, -5.0], [1.0, 1.0])


def test_soil_is_that_of_the_nearest_node():
    h = np.zeros((3, 3))
    soil = np.array([[0, 1, 0], [1, 0, 1], [0, 0, 1]], np.int8)
    t = Terrain(h, 1.0, (0.0, 0.0), soil)
    assert t.soil_at(0.49, 0.49) == 0 and t.soil_at(0.51, 0.49) == 1 and t.soil_at(1.6, 1.6) == 1
    assert t.friction_at(0.51, 0.0) == pytest.approx(0.3) and t.friction_at(0.0, 0.0) == pytest.approx(0.8)


def test_random_terrain_eq_2_1():
    t1 = random_terrain(10.0, 0.1, 0.05, 36563)
    t2 = random_terrain(10.0, 0.1, 0.05, 36563)
    t3 = random_terrain(10.0, 0.1, 0.05, 1)
    assert np.array_equal(t1.heights, t2.heights) and np.array_equal(t1.soil_index, t2.soil_index)
    assert not np.array_equal(t1.heights, t3.heights)
    h = t1.heights
    assert h.shape == (101, 101)
    assert np.all(h[0, :] == 1.0) and np.all(h[:, 0] == 1.0)
    assert np.all(h[:31, :31] == 1.0)  # the 3 m x 3 m start corner
    assert t1.rock_fraction() == pytest.approx(1 / 3, abs=1e-3)
    # The recurrence itself at a few free nodes.
    rng = np.random.default_rng(36563)
    R = rng.uniform(-1, 1, (101, 101))
    for i, j in ((31, 1), (40, 70), (100, 100)):
        assert h[i, j] == pytest.approx(
            abs(0.05 * R[i, j] + (h[i - 1, j] + h[i, j - 1] + h[i - 1, j - 1]) / 3)
        )
    assert np.all(h >= 0)


def test_random_terrain_refuses_l_over_u_above_300():
    random_terrain(30.0, 0.1, 0.05, 3)  # L/U = 300 is allowed
    with pytest.raises(TerrainError, match="L/U .* exceeds 300"):
        random_terrain(31.0, 0.1, 0.05, 3)
    with pytest.raises(TerrainError, match="'U'"):
        random_terrain(10.0, float("nan"), 0.05, 3)
    with pytest.raises(TerrainError, match="'seed'"):
        random_terrain(10.0, 0.5, 0.05, 1.5)


def test_specified_features():
    t = specified_terrain(
        {
            "size": [5, 5],
            "resolution": 0.01,
            "soil": "sand",
            "features": [
                {"type": "up_ramp", "x": 1.0, "base": 0.2, "height": 0.1},
                {"type": "crevasse", "x": 3.0, "width": 0.3, "depth": 0.25},
                {"type": "step", "x": 4.0, "height": 0.05, "y_min": 2.5},
            ],
        }
    )
    assert t.height(0.9, 1.0) == pytest.approx(0.0)
    assert t.height(1.1, 1.0) == pytest.approx(0.05)
    assert t.height(2.0, 1.0) == pytest.approx(0.1)
    assert t.slope_along(1.1, 1.0, 0.0) == pytest.approx(np.arctan(0.5))
    assert t.height(3.15, 1.0) == pytest.approx(0.1 - 0.25)
    assert t.height(3.35, 1.0) == pytest.approx(0.1)
    assert t.height(4.5, 3.0) == pytest.approx(0.15) and t.height(4.5, 2.0) == pytest.approx(0.1)
    assert t.soils[t.soil_at(2.0, 2.0)].name == "sand"


def test_plateau_peak_and_tilt():
    t = specified_terrain(
        {
            "resolution": 0.01,
            "features": [
                {"type": "plateau", "x": 1.0, "up_base": 0.2, "length": 0.3, "down_base": 0.1, "height": 0.2},
                {"type": "peak", "x": 3.0, "up_base": 0.2, "down_base": 0.4, "height": 0.1},
            ],
        }
    )
    assert (
        t.height(1.3, 1) == pytest.approx(0.2)
        and t.height(1.55, 1) == pytest.approx(0.1)
        and t.height(1.7, 1) == pytest.approx(0.0)
    )
    assert t.height(3.2, 1) == pytest.approx(0.1) and t.height(3.4, 1) == pytest.approx(0.05)
    s = specified_terrain({"resolution": 0.1, "features": [{"type": "tilt", "slope_y_deg": 20.0, "y0": 2.5}]})
    assert s.height(1.0, 3.5) == pytest.approx(np.tan(np.radians(20)))


def test_the_thesis_mesh_rounds_lengths_down_to_decimetres_and_keeps_heights():
    # Sec. 5.1: a 0.1 m mesh, every input but the heights and depths rounded down to the
    # decimetre. A 0.15 m crevasse at 2.55 m becomes 0.1 m at 2.5 m: node 2.5 at depth, its
    # walls sloping over one cell each; a 0.25 m ramp base becomes 0.2 m; a vertical step
    # rises over one cell.
    fine = {
        "features": [
            {"type": "crevasse", "x": 2.55, "width": 0.15, "depth": 0.123},
            {"type": "up_ramp", "x": 3.57, "base": 0.25, "height": 0.1},
            {"type": "step", "x": 4.51, "height": 0.07},
        ]
    }
    t = specified_terrain({**fine, "mesh": "thesis"})
    assert t.resolution == 0.1
    assert t.height(2.5, 1.0) == pytest.approx(-0.123) and t.height(2.45, 1.0) == pytest.approx(-0.0615)
    assert t.height(2.6, 1.0) == pytest.approx(0.0) and t.height(2.4, 1.0) == pytest.approx(0.0)
    assert t.height(3.6, 1.0) == pytest.approx(0.05) and t.height(3.7, 1.0) == pytest.approx(0.1)
    assert t.height(4.45, 1.0) == pytest.approx(0.1 + 0.035) and t.height(4.5, 1.0) == pytest.approx(0.17)
    f = specified_terrain(fine)  # the default mesh keeps 1 cm and the lengths
    assert (
        f.resolution == 0.01
        and f.height(2.5, 1.0) == pytest.approx(0.0)
        and f.height(2.6, 1.0) == pytest.approx(-0.123)
    )
    th = load_terrain("terrain_V_thesis", height=0.3, width=0.25)  # overrides are rounded as inputs are
    assert th.height(2.5, 2.5) == pytest.approx(-0.3) and th.height(2.6, 2.5) == pytest.approx(-0.3)
    assert th.height(2.7, 2.5) == pytest.approx(0.0)
    with pytest.raises(TerrainError, match="'mesh' = 'coarse'; allowed: fine, thesis"):
        specified_terrain({"mesh": "coarse"})
    with pytest.raises(TerrainError, match="contradicts it"):
        specified_terrain({"mesh": "thesis", "resolution": 0.01})


@pytest.mark.parametrize(
    "feature, words",
    [
        ({"type": "volcano", "x": 1}, "type = 'volcano'"),
        ({"type": "step", "height": 0.1}, "needs 'x'"),
        ({"type": "step", "x": 1, "height": float("nan")}, "features[0].height"),
        ({"type": "up_ramp", "x": 1, "base": -0.1, "height": 0.1}, "features[0].base"),
        ({"type": "step", "x": 1, "height": 0.1, "colour": "red"}, "unknown field 'colour'"),
        ({"type": "crevasse", "x": 1, "width": 0.2, "depth": 0.1, "wall_base": 0.2}, "wall_base"),
    ],
)
def test_bad_features_are_named(feature, words):
    with pytest.raises(TerrainError) as exc:
        specified_terrain({"features": [feature]})
    assert words in str(exc.value)


def test_every_preset_loads_and_overrides():
    names = set(terrain_presets())
    assert {
        "flat",
        "terrain_I",
        "terrain_II",
        "terrain_III",
        "terrain_IV",
        "terrain_V",
        "terrain_VI",
        "side_slope",
        "mars_random",
    } <= names
    assert {f"terrain_{n}_thesis" for n in ("I", "II", "III", "IV", "V", "VI")} <= names
    for n in names:
        t = load_terrain(n)
        assert t.name == n and "start" in t.scenario
    t = load_terrain("terrain_I", height=0.15)
    assert t.height(4.0, 2.5) == pytest.approx(0.15)
    v = load_terrain("terrain_V", height=0.3, soil="sand")
    assert v.height(2.55, 2.5) == pytest.approx(-0.3) and v.soils[v.soil_at(1, 1)].name == "sand"
    with pytest.raises(TerrainError, match="no main feature"):
        load_terrain("flat", height=0.1)
    with pytest.raises(TerrainError, match="random terrain has no main feature"):
        load_terrain("mars_random", height=0.1)
    with pytest.raises(TerrainError, match="unknown terrain 'moon'"):
        load_terrain("moon")


def test_malformed_terrain_yaml(tmp_path):
    f = tmp_path / "t.yaml"
    f.write_text("kind: specified\nfeatures: [ {type: step\n")
    with pytest.raises(TerrainError, match="malformed YAML"):
        load_terrain(str(f))
    f.write_text("kind: lunar\n")
    with pytest.raises(TerrainError, match="kind = 'lunar'"):
        load_terrain(str(f))
    f.write_text("kind: random\nL: 10\nU: 0.01\nP_max: 0.1\nseed: 1\n")
    with pytest.raises(TerrainError, match="exceeds 300"):
        load_terrain(str(f))


def test_height_maps_from_npy_csv_png(tmp_path):
    rng = np.random.default_rng(5)
    h = rng.uniform(0, 0.5, (7, 5))
    np.save(tmp_path / "h.npy", h)
    np.savetxt(tmp_path / "h.csv", h, delimiter=",")
    a = height_map_from_file(tmp_path / "h.npy", 0.2)
    b = height_map_from_file(tmp_path / "h.csv", 0.2, origin=(1.0, 2.0))
    assert np.allclose(a.heights, h) and np.allclose(b.heights, h)
    assert b.height(1.0 + 0.4, 2.0 + 0.6) == pytest.approx(h[2, 3])
    # 16-bit PNG as Gazebo: column = x, top row = largest y.
    from PIL import Image

    img = np.zeros((5, 7), np.uint16)  # rows = y (top = max), cols = x
    img[0, 6] = 65535  # top-right pixel: x max, y max
    img[4, 0] = 32768  # bottom-left: x 0, y 0
    Image.fromarray(img).save(tmp_path / "h.png")
    p = height_map_from_file(tmp_path / "h.png", 0.1, height_scale=2.0, height_offset=-1.0)
    assert p.shape == (7, 5)
    assert p.heights[6, 4] == pytest.approx(1.0) and p.heights[0, 0] == pytest.approx(
        -1.0 + 2.0 * 32768 / 65535
    )
    yaml_file = tmp_path / "t.yaml"
    yaml_file.write_text("kind: file\npath: h.npy\nresolution: 0.25\nsoil: sand\n")
    t = load_terrain(str(yaml_file))
    assert t.resolution == 0.25 and t.soils[t.soil_at(0, 0)].name == "sand"
    bad = tmp_path / "nan.npy"
    np.save(bad, np.array([[0.0, np.nan], [0.0, 0.0]]))
    with pytest.raises(TerrainError, match=r"node \(0, 1\)"):
        height_map_from_file(bad, 0.1)
    with pytest.raises(TerrainError, match="unknown format"):
        (tmp_path / "h.txt").write_text("1")
        height_map_from_file(tmp_path / "h.txt", 0.1)
    with pytest.raises(TerrainError, match="no such file"):
        height_map_from_file(tmp_path / "missing.npy", 0.1)


def test_a_crop_reads_bit_for_bit_as_the_map_it_was_cut_from():
    # The look-ahead judges its candidates on the map cropped to their window: a point must
    # fall in the same cell at the same place in it whatever the window, or a marginal run
    # parts from the map's over the last bit of a shifted origin.
    terrain = load_terrain("mars_random")
    part = terrain.crop(4.03, 8.31, 4.67, 9.52)
    inner = part.crop(5.0, 7.0, 5.5, 8.0)
    rng = np.random.default_rng(3)
    x, y = rng.uniform(5.0, 7.0, 2000), rng.uniform(5.5, 8.0, 2000)
    for t in (part, inner):
        assert np.array_equal(t.height(x, y), terrain.height(x, y))
        assert np.array_equal(t.height_and_slope(x, y)[1], terrain.height_and_slope(x, y)[1])
        assert np.array_equal(t.normal(x, y), terrain.normal(x, y))
        assert np.array_equal(t.soil_at(x, y), terrain.soil_at(x, y))
    # the window's edge nodes keep the map's normals too (not one-sided differences)
    x0, x1, y0, y1 = part.bounds
    ex, ey = np.full(50, x0 + 1e-3), np.linspace(y0 + 1e-3, y1 - 1e-3, 50)
    assert np.array_equal(part.height_and_slope(ex, ey)[1], terrain.height_and_slope(ex, ey)[1])
    assert not np.any(np.isnan(part.height(x0 + 1e-9, ey))) and np.all(np.isnan(part.height(x0 - 0.01, ey)))
