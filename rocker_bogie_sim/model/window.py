"""The feature window: a run measured over the feature it tests, as the thesis reports its runs
("crossed a crevasse of depth ... in ... seconds using ... joules of work") and
compares designs (efficiency and average power at half the maximum height or depth). The
window opens when wheel one's contact point reaches the feature's first node and closes when
every wheel's contact point is past its last node; the compiled step snapshots the run's totals
at both (``track_window_of``), and ``window_figures`` turns them into the window's time, work,
efficiency and average power beside the approach before it and the departure after it.
"""

from __future__ import annotations

import numpy as np

from .jit import kernel
from .kinematics import Q_Z

__all__ = [
    "WINDOW_FIELDS",
    "N_WINDOW",
    "WINDOW_BEFORE",
    "WINDOW_ON",
    "WINDOW_AFTER",
    "track_window_of",
    "window_figures",
]


#: The run totals a feature window snapshots when it opens and closes (``ROVER_T.window_open``,
#: ``window_close``): time (s), distance (m), the drive work and braking energy (J), the work
#: against the soil's rolling resistance (J) and the body height z (m).
WINDOW_FIELDS = ("time", "distance", "work_drive", "work_brake", "work_resistance", "z")


N_WINDOW = len(WINDOW_FIELDS)


#: Window phases (``ROVER_T.window_phase``).
WINDOW_BEFORE, WINDOW_ON, WINDOW_AFTER = 0, 1, 2


@kernel
def _window_snapshot(st, out):
    """The run's totals now (``WINDOW_FIELDS``) into ``out``."""
    out[0], out[1], out[2] = st.time, st.distance, st.work_drive
    out[3], out[4], out[5] = st.work_brake, st.work_resistance, st.q[Q_Z]


@kernel
def track_window_of(st):
    """The feature window (the module doc) of one rover ``st`` (``ROVER_T``): it opens when
    wheel one's contact point reaches x = ``st.window[0]`` (the feature's first node) and closes
    when every wheel's contact point is beyond x = ``st.window[1]`` (its last node), the totals
    taken at the end of that step (after a reset: at rest). Features lie across the path, the
    rover driving toward +x."""
    if st.window_phase == WINDOW_AFTER or np.isnan(st.window[0]):
        return
    pts = st.contact.point
    if st.window_phase == WINDOW_BEFORE:
        if not pts[0, 0] >= st.window[0]:
            return
        _window_snapshot(st, st.window_open)
        st.window_phase = WINDOW_ON
    last = pts[0, 0]
    for w in range(1, 6):
        last = min(last, pts[w, 0])
    if last > st.window[1]:
        _window_snapshot(st, st.window_close)
        st.window_phase = WINDOW_AFTER


def _part(a: np.ndarray, b: np.ndarray) -> dict[str, float]:
    """The run's totals from ``a`` to ``b`` (``WINDOW_FIELDS`` arrays): time s, distance m,
    drive work J, motor energy J (drive work plus braking energy), the work against the soil's
    rolling resistance J and the body's height gained m."""
    d = b - a
    return {
        "time_s": float(d[0]),
        "distance_m": float(d[1]),
        "work_J": float(d[2]),
        "energy_J": float(d[2] + d[3]),
        "resistance_work_J": float(d[4]),
        "height_gain_m": float(d[5]),
    }


def window_figures(
    feature_height: float,
    window: np.ndarray,
    phase: int,
    opened: np.ndarray,
    closed: np.ndarray,
    start: np.ndarray,
    end: np.ndarray,
    weight: float,
) -> dict | None:
    """A run's feature window (None without one): ``window`` the x (m) of the feature's first and
    last node, ``phase`` and the totals at its opening and closing (``ROVER_T``), ``start`` and
    ``end`` the run's totals at its start and now (``WINDOW_FIELDS`` arrays), ``weight`` m_t g
    (N), ``feature_height`` p_2 (m): the height of the ground beyond the feature over the ground
    before it, on the rover's path. The window's totals (to the run's end while it is still open),
    with its efficiency m_t g p_2 / energy (Sec. 5.2: "the work required to surmount the hill is
    just the potential energy or m_t g p_2"; None where the feature gains no height) and average
    power energy / time (W), and the approach before it and the departure after it, so that
    approach + window + departure are the run's totals. ``height_gain_m`` is the body's own rise
    over the window, which lags p_2 by the links' settling (the joints' rate bound)."""
    if not np.all(np.isfinite(window)):
        return None
    entered, shut = phase >= WINDOW_ON, phase == WINDOW_AFTER
    a = opened if entered else end
    b = closed if shut else end
    out: dict = {"x_m": [float(window[0]), float(window[1])], "entered": bool(entered), "closed": bool(shut)}
    out.update(_part(a, b))
    out["feature_height_m"] = float(feature_height)
    lift = weight * max(float(feature_height), 0.0)
    energy, soil = out["energy_J"], out["resistance_work_J"]
    out["efficiency"] = lift / energy if energy > 0 and lift > 0 else None
    out["efficiency_with_soil_work"] = (lift + soil) / energy if energy > 0 and lift + soil > 0 else None
    out["average_power_W"] = energy / out["time_s"] if out["time_s"] > 0 else None
    out["approach"] = _part(start, a)
    out["departure"] = _part(b, end)
    return out
