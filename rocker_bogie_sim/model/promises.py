"""A followed verdict held as a promise: the predicted track the look-ahead drove, against which
the rover is measured at every control step (``Promise``), and the record of how each promise
ended (``PromiseRecord``). The ``Navigator`` (``autonomy``) makes and checks them.

Times are simulated seconds; positions m in the map frame; angles rad.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import ParameterError

__all__ = ["PromiseRecord", "Promise"]


@dataclass
class PromiseRecord:
    """One verdict the planner followed: ``plan`` number, ray ``heading`` (rad), taken at
    ``start_t`` from ``start`` (x, y); ``outcome`` open, kept or broken, ``end_t`` and
    ``where`` (x, y) it ended, ``why`` it broke (or how it was kept), ``deviation`` (m) and
    ``lag`` (s): the largest seen; ``unknown_fraction`` / ``uncertain_fraction``: the verdict's
    (``Judgement``)."""

    plan: int
    heading: float
    start_t: float
    start: tuple[float, float]
    outcome: str = "open"
    end_t: float | None = None
    where: tuple[float, float] | None = None
    why: str = ""
    deviation: float = 0.0
    lag: float = 0.0
    unknown_fraction: float = 0.0
    uncertain_fraction: float = 0.0

    def as_dict(self) -> dict[str, Any]:
        return {
            "plan": self.plan,
            "heading_deg": round(math.degrees(self.heading), 3),
            "start_time_s": self.start_t,
            "start": list(self.start),
            "outcome": self.outcome,
            "end_time_s": self.end_t,
            "where": None if self.where is None else list(self.where),
            "why": self.why,
            "max_deviation_m": self.deviation,
            "max_lag_s": self.lag,
            "unknown_fraction": round(self.unknown_fraction, 4),
            "uncertain_fraction": round(self.uncertain_fraction, 4),
        }


class Promise:
    """A predicted track held against the rover: ``track`` (T, 3) of (t s, x m, y m), shifted
    in time by ``delay`` s (the rover set off that much later than the look-ahead's start)."""

    def __init__(self, track: np.ndarray, deviation: float, lag: float, delay: float = 0.0):
        tr = np.asarray(track, float).reshape(-1, 3).copy()
        if tr.shape[0] == 0 or not np.all(np.isfinite(tr)):
            raise ParameterError("track", track, "needs at least one finite (t, x, y) point")
        tr[:, 0] += float(delay)
        if tr.shape[0] == 1:
            tr = np.vstack([tr, tr])
        self.track = tr
        self.deviation_tol = float(deviation)
        self.lag_tol = float(lag)
        self.k = 0  # the segment last matched (progress along the track only goes forward)
        self.done = False  # the rover passed the track's end
        # the segments (start, direction, squared length, length), for ``measure``
        self._a = tr[:-1, 1:]
        self._d = tr[1:, 1:] - self._a
        self._l2 = self._d[:, 0] * self._d[:, 0] + self._d[:, 1] * self._d[:, 1]
        self._len = np.sqrt(self._l2)
        # the same, each coordinate contiguous, the squared length 1 where it is 0 (where the
        # parameter along the segment is 0 whatever it divides), and the segments' indices
        self._ax, self._ay = self._a[:, 0].copy(), self._a[:, 1].copy()
        self._dx, self._dy = self._d[:, 0].copy(), self._d[:, 1].copy()
        self._point = self._l2 == 0.0
        self._any_point = bool(self._point.any())
        self._l2_safe = np.where(self._point, 1.0, self._l2)
        self._idx = np.arange(len(self._l2))
        self._last = None  # the last measure's (key of a repeat, its k0, u, nearest, which)

    def measure(self, t: float, xy) -> tuple[float, float]:
        """(distance m from the track, lag s: how long after the track passed there the rover
        is there) for the rover at ``xy`` at time ``t``; the match moves forward along the
        track only, up to a metre ahead of the last.

        The segments from the last match on are taken in order: each one's nearest point to
        the rover, the nearest so far kept (the first of equals); the scan stops at the first
        segment that ends more than a metre plus the nearest distance past the last match and
        lies beyond the nearest one. Vectorized over the segments (the track holds one point a
        look-ahead step, hundreds a metre)."""
        px, py = (float(v) for v in np.asarray(xy, float).reshape(2))
        k0 = self.k
        key = struct.pack("2dq", px, py, k0)
        last = self._last
        if last is not None and last[0] == key:
            # measured from here just before, from an earlier match (the control step's second
            # look): the segments from this match on are the same, and so are the nearest so
            # far and its segment from this match on (the match was nearer than every segment
            # before it); only the track's length from here on is summed anew
            w = k0 - last[1]
            u, nearest, which = last[2][w:], last[3][w:], last[4][w:] - w
            idx = self._idx[: len(u)]
        else:
            ax, ay, dx, dy = self._ax[k0:], self._ay[k0:], self._dx[k0:], self._dy[k0:]
            u = ((px - ax) * dx + (py - ay) * dy) / self._l2_safe[k0:]
            u = u.clip(0.0, 1.0)
            if self._any_point:
                u = np.where(self._point[k0:], 0.0, u)
            dist = np.hypot(ax + u * dx - px, ay + u * dy - py)
            nearest = np.minimum.accumulate(dist)  # the nearest so far, segment by segment
            closer = np.empty(len(dist), bool)  # nearer than every segment before it
            closer[0] = dist[0] < math.inf
            np.less(dist[1:], nearest[:-1], out=closer[1:])
            idx = self._idx[: len(dist)]
            which = np.maximum.accumulate(np.where(closer, idx, 0))  # its (first) segment
        stop = (np.cumsum(self._len[k0:]) > 1.0 + nearest) & (idx > which)
        j = int(stop.argmax())
        if not stop[j]:
            j = len(u) - 1
        dist_j, k, u_k = float(nearest[j]), int(which[j]), float(u[which[j]])
        self.k = k = k0 + k
        self._last = (struct.pack("2dq", px, py, k), k0, u, nearest, which)
        tr = self.track
        if k == len(self._a) - 1 and u_k >= 1.0:
            self.done = True
        t_there = tr[k, 0] + u_k * (tr[k + 1, 0] - tr[k, 0])
        return dist_j, float(t - t_there)

    def check(self, t: float, xy) -> tuple[str, float, float]:
        """('' or why it is broken, distance m, lag s) for the rover at ``xy`` at ``t``."""
        dist, lag = self.measure(t, xy)
        if self.done:
            return "", dist, lag  # past the end: the next look-ahead's lead takes over
        if dist > self.deviation_tol:
            return f"off the predicted track by {dist:.3f} m (tolerance {self.deviation_tol:g} m)", dist, lag
        if lag > self.lag_tol:
            return f"behind the predicted track by {lag:.1f} s (tolerance {self.lag_tol:g} s)", dist, lag
        return "", dist, lag

    def to_end(self, xy) -> float:
        """How far (m) ``xy`` is from passing the track's end (``done``): its distance to the line
        across the last segment at its end (inf where that segment has no length)."""
        if self._point[-1]:
            return math.inf
        (dx, dy), (ex, ey) = self._d[-1].tolist(), self.track[-1, 1:].tolist()
        return ((ex - float(xy[0])) * dx + (ey - float(xy[1])) * dy) / float(self._len[-1])

    def margin(self, dist: float, lag: float) -> tuple[float, float]:
        """How far (m) and how long (s) the rover is from breaking the promise."""
        return self.deviation_tol - dist, self.lag_tol - lag
