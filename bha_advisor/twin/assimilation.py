"""The twin's memory of the well: regressor rows, calibration, hindcast and bit projection.

Pure and deterministic (docs/model.md §7). The advisor adds one regressor row per advisory (the
model terms in force at the current bit depth) and one station per survey. On a survey the
assimilator, in this order:

1. scores the hindcast of the interval (calibrated, uncalibrated, constant rate), *before*
   the update;
2. updates the calibration from the interval's depth-weighted regressors (when online);
3. restarts the projection to the bit from the new station, through the rows drilled since;
4. forgets the rows no later interval can need (bounded by :data:`MAX_ROWS` in any case).

Between surveys each new row advances the projection to the bit incrementally, so an
advisory only integrates the stretch ahead of the bit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from bha_advisor.twin.calibration import (
    MIN_INTERVAL_M,
    CalibrationConfig,
    CalibrationState,
    Station,
    UpdateReport,
    interval_regressors,
    prior_state,
    update,
)
from bha_advisor.twin.hindcast import HindcastRecord
from bha_advisor.twin.projection import (
    NAN_STATION,
    Path,
    ProjectedStation,
    Row,
    azimuth_sigma,
    march_rows,
)
from bha_advisor.well.geometry import min_curvature_step, wrap_angle

MAX_ROWS = 500_000  # regressor rows kept at most (oldest dropped first): bounded memory


@dataclass(frozen=True)
class TwinConfig:
    """What the assimilator needs beyond the filter: mode, look-ahead and tie-in."""

    online: bool = True
    ahead_m: float = 30.0
    tie_in_tvd_m: float = 0.0
    tie_in_north_m: float = 0.0
    tie_in_east_m: float = 0.0
    chord_offset_m: float = 0.0  # the BHA chord's midpoint behind the bit (ell/2): where Kw's theta is taken
    calibration: CalibrationConfig = field(default_factory=CalibrationConfig)


@dataclass(frozen=True)
class Projection:
    """The projection of one advisory: at the bit and ``ahead_m`` beyond it."""

    bit: ProjectedStation
    ahead: ProjectedStation


def _deepen(path: Path | None, x: tuple[float, ...], deepest: float, prev: Row | None, row: Row) -> float:
    """A row at a new deepest bit depth advances ``path`` there with the previous row's terms
    (the ones in force while the bit drilled to it); returns the deepest depth after the row."""
    d = row.bit_depth_m
    if d == d and d > deepest:
        if prev is not None and path is not None and d > path.md_m:
            path.advance(d, x, prev.kw0, prev.ks, prev.k_force_build, prev.k_force_right)
        return d
    return deepest


class SurveyAssimilator:
    """Rows, stations, the calibration state and the hindcast of one well.

    Args:
        config: Mode, look-ahead, tie-in and the filter's configuration.
        state: A saved calibration state to start from (None: the prior).
    """

    def __init__(self, config: TwinConfig, state: CalibrationState | None = None) -> None:
        self.config = config
        self.prior = prior_state(config.calibration)
        self.state = state if state is not None else self.prior
        self.rows: list[Row] = []
        self.floor_m = -math.inf  # deepest bit depth before rows[0]
        self.hindcasts: list[HindcastRecord] = []
        self.reports: list[UpdateReport] = []
        self.last_report: UpdateReport | None = None
        self.stations: list[Station] = []  # the last three accepted stations
        self.position: tuple[float, float, float] | None = None  # of stations[-1]
        self._path: Path | None = None
        self._deepest = -math.inf
        self._prev_row: Row | None = None
        self._x = self._parameters_in_use()
        self._refresh_covariance()
        if self.state.last_station is not None:
            self.stations = [self.state.last_station]
            self._start_path(self.state.last_station)

    # -- state ----------------------------------------------------------------------------

    @property
    def x(self) -> tuple[float, float, float, float]:
        """The parameters in use (internal units): calibrated, or the prior when offline."""
        return self._x  # type: ignore[return-value]

    def reset(self) -> None:
        """Back to the prior; the rows and stations are kept."""
        last = self.stations[-1] if self.stations else None
        self.state = replace(self.prior, last_station=last, md_m=last.md_m if last else math.nan)
        self._x = self._parameters_in_use()
        self._refresh_covariance()
        if last is not None:
            self._start_path(last)

    def reconfigure(self, config: TwinConfig) -> None:
        """New mode, look-ahead or filter settings; the state, rows and stations are kept."""
        self.config = config
        self.prior = prior_state(config.calibration)
        self._x = self._parameters_in_use()
        self._refresh_covariance()
        if self.stations:
            self._start_path(self.stations[-1])

    def _parameters_in_use(self) -> tuple[float, ...]:
        return tuple(float(v) for v in (self.state.mean if self.config.online else self.prior.mean))

    def _refresh_covariance(self) -> None:
        self.reported = (
            tuple(float(v) for v in self.state.values()),
            tuple(float(v) for v in self.state.sigmas()),
        )
        p = self.state.covariance
        self._p = [[float(v) for v in row] for row in p]
        self._q = [float(v) for v in np.diag(self.config.calibration.process_per_m())]

    def quad(self, j: tuple[float, float, float, float], extra_m: float) -> float:
        """j (P + Q extra_m) j^T in plain floats (the per-advisory variance, no numpy)."""
        p = self._p
        s = 0.0
        for a in range(4):
            ja = j[a]
            if ja:
                row = p[a]
                s += ja * (row[0] * j[0] + row[1] * j[1] + row[2] * j[2] + row[3] * j[3])
        if extra_m > 0.0:
            q = self._q
            s += extra_m * (q[0] * j[0] ** 2 + q[1] * j[1] ** 2 + q[2] * j[2] ** 2 + q[3] * j[3] ** 2)
        return s

    # -- rows -----------------------------------------------------------------------------

    def add_row(self, row: Row) -> None:
        """One advisory's terms at the current bit depth; advances the bit projection."""
        self._keep(row)
        self._deepest = _deepen(self._path, self._x, self._deepest, self._prev_row, row)
        self._prev_row = row

    def _keep(self, row: Row) -> None:
        """Append a row, first dropping the oldest tenth when MAX_ROWS are held (their deepest
        bit depth becomes the floor)."""
        rows = self.rows
        if len(rows) >= MAX_ROWS:
            drop = len(rows) // 10
            for r in rows[:drop]:
                if r.bit_depth_m == r.bit_depth_m and r.bit_depth_m > self.floor_m:
                    self.floor_m = r.bit_depth_m
            del rows[:drop]
        rows.append(row)

    def _arrays(self) -> tuple[np.ndarray, ...]:
        rows = self.rows
        return (
            np.fromiter((r.bit_depth_m for r in rows), float, len(rows)),
            np.fromiter((r.stamp_ns for r in rows), np.int64, len(rows)),
            np.fromiter((r.k_force_build for r in rows), float, len(rows)),
            np.fromiter((r.kw0 for r in rows), float, len(rows)),
            np.fromiter((r.ks for r in rows), float, len(rows)),
            np.fromiter((r.k_force_right for r in rows), float, len(rows)),
        )

    # -- surveys --------------------------------------------------------------------------

    def _start_path(self, st: Station) -> None:
        self._path = Path(st.md_m, st.inclination_rad, st.azimuth_rad)
        march_rows(self._path, self.rows, self._x, max(self._deepest, st.md_m), self.floor_m)

    def _hindcast(self, prev: Station, new: Station) -> HindcastRecord | None:
        if len(self.stations) < 2:
            return None
        before = self.stations[-2]
        cfg = self.config.calibration
        preds_i: list[float] = []
        preds_a: list[float] = []
        sig_i = sig_a = math.nan
        for k, x in enumerate((self._x, tuple(float(v) for v in self.prior.mean))):
            path = Path(prev.md_m, prev.inclination_rad, prev.azimuth_rad)
            march_rows(path, self.rows, x, new.md_m, self.floor_m)
            if path.md_m < new.md_m:  # no rows at all: nothing to project with
                return None
            preds_i.append(path.inclination_rad)
            preds_a.append(path.azimuth_rad)
            if k == 0:
                cov = (
                    self.state.covariance_at(prev.md_m, cfg)
                    + cfg.process_per_m() * (new.md_m - prev.md_m) / 3.0
                )
                sig_i, sig_a = path.sigmas(cov, 0.0, 0.0)
                sig_i = math.hypot(sig_i, math.sqrt(2.0) * cfg.inclination_sigma_rad)
                sig_a = math.sqrt(
                    sig_a**2
                    + azimuth_sigma(cfg.cross_axial_sigma_rad, prev.inclination_rad) ** 2
                    + azimuth_sigma(cfg.cross_axial_sigma_rad, new.inclination_rad) ** 2
                )
        d_prev = prev.md_m - before.md_m
        length = new.md_m - prev.md_m
        build = (prev.inclination_rad - before.inclination_rad) / d_prev
        turn = wrap_angle(prev.azimuth_rad - before.azimuth_rad) / d_prev
        preds_i.append(min(max(prev.inclination_rad + build * length, 0.0), math.pi))
        preds_a.append(prev.azimuth_rad + turn * length)
        return HindcastRecord(
            prev.md_m,
            new.md_m,
            new.inclination_rad,
            new.azimuth_rad,
            (preds_i[0], preds_i[1], preds_i[2]),
            (preds_a[0], preds_a[1], preds_a[2]),
            sig_i,
            sig_a,
        )

    def on_survey(self, new: Station) -> UpdateReport:
        """Score, update, restart the bit projection and forget what no interval needs."""
        prev = self.state.last_station
        cfg = self.config.calibration
        state: CalibrationState
        report: UpdateReport
        if prev is None or new.md_m - prev.md_m < MIN_INTERVAL_M:
            state, report = update(self.state, new, None, cfg)  # anchors, or names the short interval
        else:
            rec = self._hindcast(prev, new)
            if rec is not None:
                self.hindcasts.append(rec)
            if not self.config.online:
                state = replace(self.state, last_station=new, md_m=new.md_m)
                report = UpdateReport(prev.md_m, new.md_m, "skipped", "")
            else:
                depth, stamp, kfb, kw0, ks, kfr = self._arrays()
                th = np.interp(
                    depth - self.config.chord_offset_m,
                    [prev.md_m, new.md_m],
                    [prev.inclination_rad, new.inclination_rad],
                )
                reg = interval_regressors(
                    depth,
                    stamp,
                    kfb,
                    kw0 + ks * np.sin(th),
                    kfr,
                    prev.md_m,
                    new.md_m,
                    prev.stamp_ns,
                    new.stamp_ns,
                    self.floor_m,
                )
                state, report = update(self.state, new, reg, cfg)
        if state.last_station is new:  # the station was accepted as the next interval's start
            self.stations = [*self.stations[-2:], new]
            if self.position is None:
                c = self.config
                self.position = (c.tie_in_tvd_m, c.tie_in_north_m, c.tie_in_east_m)
            elif prev is not None:
                self.position = min_curvature_step(
                    *self.position,
                    prev.md_m,
                    prev.inclination_rad,
                    prev.azimuth_rad,
                    new.md_m,
                    new.inclination_rad,
                    new.azimuth_rad,
                )
        self.state = state
        self._x = self._parameters_in_use()
        self._refresh_covariance()
        self.reports.append(report)
        self.last_report = report
        if state.last_station is new:
            self._prune(new)
            self._start_path(new)
        return report

    def _prune(self, st: Station) -> None:
        """Drop the rows whose span ended before the station (by depth and by stamp)."""
        rows = self.rows
        deepest = self.floor_m
        keep_from = len(rows)
        for k in range(len(rows)):
            d = rows[k].bit_depth_m
            nxt = rows[k + 1] if k + 1 < len(rows) else None
            d_next = max(deepest, d if d == d else -math.inf)
            if nxt is not None and nxt.bit_depth_m == nxt.bit_depth_m:
                d_next = max(d_next, nxt.bit_depth_m)
            if nxt is None or d_next > st.md_m or nxt.stamp_ns > st.stamp_ns:
                keep_from = k
                break
            if d == d and d > deepest:
                deepest = d
        self.floor_m = deepest
        del rows[:keep_from]

    # -- projection -----------------------------------------------------------------------

    def project(self, current: Row, bit_md_m: float) -> Projection:
        """The projection at the bit (through the recorded rows) and ahead (current inputs)."""
        if self._path is None or not self.stations:
            return Projection(NAN_STATION, NAN_STATION)
        cfg = self.config.calibration
        st0 = self.stations[-1]
        path = self._path.copy()
        if bit_md_m == bit_md_m and bit_md_m > path.md_m:
            path.advance(
                bit_md_m, self._x, current.kw0, current.ks, current.k_force_build, current.k_force_right
            )
        sig_i0 = cfg.inclination_sigma_rad
        sig_a0 = azimuth_sigma(cfg.cross_axial_sigma_rad, st0.inclination_rad)
        pos0 = self.position
        bit = self._station(path, st0, sig_i0, sig_a0, pos0)
        ahead_path = path.copy()
        ahead_path.advance(
            path.md_m + self.config.ahead_m,
            self._x,
            current.kw0,
            current.ks,
            current.k_force_build,
            current.k_force_right,
        )
        ahead = self._station(
            ahead_path,
            st0,
            sig_i0,
            sig_a0,
            None,
            None
            if pos0 is None
            else (path.md_m, path.inclination_rad, path.azimuth_rad, bit.tvd_m, bit.north_m, bit.east_m),
        )
        return Projection(bit, ahead)

    def _station(
        self,
        path: Path,
        st0: Station,
        sig_i0: float,
        sig_a0: float,
        pos0: tuple[float, float, float] | None,
        start: tuple[float, float, float, float, float, float] | None = None,
    ) -> ProjectedStation:
        """A projected station; its position by minimum curvature from the survey at pos0, or from
        ``start`` = (md, inc, azi, tvd, north, east)."""
        third = max(path.md_m - st0.md_m, 0.0) / 3.0 + max(st0.md_m - self.state.md_m, 0.0)
        var_i = self.quad((path.s_fb, path.s_w, path.s_len, 0.0), third) + sig_i0 * sig_i0
        var_a = self.quad((path.s_fr, 0.0, 0.0, path.s_inv), third) + sig_a0 * sig_a0
        pos = (math.nan, math.nan, math.nan)
        if start is not None:
            md1, i1, a1, tvd, north, east = start
            pos = min_curvature_step(
                tvd, north, east, md1, i1, a1, path.md_m, path.inclination_rad, path.azimuth_rad
            )
        elif pos0 is not None:
            pos = min_curvature_step(
                *pos0,
                st0.md_m,
                st0.inclination_rad,
                st0.azimuth_rad,
                path.md_m,
                path.inclination_rad,
                path.azimuth_rad,
            )
        two_pi = 2.0 * math.pi
        return ProjectedStation(
            path.md_m,
            path.inclination_rad,
            math.sqrt(max(var_i, 0.0)),
            path.azimuth_rad % two_pi,
            math.sqrt(max(var_a, 0.0)),
            *pos,
        )

    # -- batch support (bha_advisor/twin/batch.py) ------------------------------------------

    def track_rows(
        self, rows: list[Row], bit_md_m: list[float]
    ) -> tuple[list[tuple[float, ...]], tuple[Path | None, float, Row | None]]:
        """What :meth:`add_row` then :meth:`project` of each row in turn start from; nothing changes.

        Returns, per row, the bit path :meth:`project` advances to the bit (md, inclination,
        azimuth, s_fb, s_w, s_len, s_fr, s_inv, already at ``bit_md_m`` when that is deeper),
        and the state (path, deepest depth, previous row) after all rows but the last, for
        :meth:`commit_rows`. The same arithmetic as :meth:`add_row`, in the same order.
        """
        x = self._x
        path = self._path.copy() if self._path is not None else None
        deepest = self._deepest
        prev = self._prev_row
        out: list[tuple[float, ...]] = []
        after: tuple[Path | None, float, Row | None] = (self._path, deepest, prev)
        last = len(rows) - 1
        for k, row in enumerate(rows):
            deepest = _deepen(path, x, deepest, prev, row)
            prev = row
            if k == last - 1:
                after = (path.copy() if path is not None else None, deepest, prev)
            if path is None:
                out.append(())
                continue
            cur = path
            b = bit_md_m[k]
            if b == b and b > path.md_m:
                cur = path.copy()
                cur.advance(b, x, row.kw0, row.ks, row.k_force_build, row.k_force_right)
            out.append((cur.md_m, cur.inclination_rad, cur.azimuth_rad, cur.s_fb, cur.s_w, cur.s_len,
                        cur.s_fr, cur.s_inv))
        return out, after

    def commit_rows(self, rows: list[Row], after: tuple[Path | None, float, Row | None]) -> None:
        """:meth:`add_row` of each row, given the state :meth:`track_rows` computed after them."""
        for row in rows:
            self._keep(row)
        if rows:
            self._path, self._deepest, self._prev_row = after

    def has_bit_path(self) -> bool:
        """Whether :meth:`project` projects (a station and a bit path), rather than NaN."""
        return self._path is not None and bool(self.stations)

    def quad_matrices(self) -> tuple[list[list[float]], list[float]]:
        """The covariance and the random walk per metre that :meth:`quad` uses (plain floats)."""
        return self._p, self._q

    def projection_start(self) -> tuple[Station, float, float, tuple[float, float, float] | None, float]:
        """What :meth:`project` starts from: the station, its sigmas, its position, the state's md."""
        cfg = self.config.calibration
        st0 = self.stations[-1]
        return (st0, cfg.inclination_sigma_rad, azimuth_sigma(cfg.cross_axial_sigma_rad, st0.inclination_rad),
                self.position, self.state.md_m)
