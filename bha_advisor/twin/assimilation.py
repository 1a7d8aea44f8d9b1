"""The twin's memory of the well: regressor rows, calibration, hindcast and bit projection.

Pure and deterministic (docs/model.md §7). The advisor adds one regressor row per advisory (the
model terms in force at the current bit depth) and one station per survey. On a survey the
assimilator, in this order:

0. checks the station (:mod:`bha_advisor.twin.survey_qc`): a rejected station is named in
   :attr:`SurveyAssimilator.rejected_stations` and the update report, and nothing else changes;
1. scores the hindcast of the interval (calibrated, uncalibrated, constant rate and the
   published average of the twin and constant rate), *before* the update, and updates the
   average's weights by the likelihood of the errors (forgetting
   ``TwinConfig.average_forgetting`` per survey);
2. updates the calibration from the interval's depth-weighted regressors (when online);
3. restarts the projection to the bit from the new station, through the rows drilled since;
4. forgets the rows no later interval can need (bounded by :data:`MAX_ROWS` in any case).

Between surveys each new row advances the projection to the bit incrementally, so an
advisory only integrates the stretch ahead of the bit.

Continuous inclination (docs/twin.md, "Continuous inclination"): each MWD reading is judged
(:func:`~bha_advisor.twin.samples_continuous.judge_reading`: stamp, value, rate limit, spike)
and a kept reading at least ``continuous.interval_m`` of sensor depth beyond the open
interval's first reading closes that interval: an observation of the same kind as a survey
pair (the interval-mean update over the regressors the bit drilled there), with the readings'
own noise. It moves the calibration between surveys (and so the projection to the bit); the
hindcast stays survey to survey: each interval is projected with the calibration as the
previous survey left it, so its scores compare with and without continuous readings.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from bha_advisor.errors import InvalidInputError
from bha_advisor.twin.calibration import (
    LOG_SCORE_CAP,
    MIN_INTERVAL_M,
    SMALL_INCLINATION_RAD,
    CalibrationConfig,
    CalibrationState,
    FilterBank,
    IntervalRegressors,
    Station,
    UpdateReport,
    clip_gravity_gain,
    design,
    interval_mean_update,
    interval_regressors,
    new_bank,
    prior_state,
    rated_steering_prior,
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
    station_fields,
    track_rows,
)
from bha_advisor.twin.samples_continuous import (
    AZIMUTH_DROPPED,
    LEFT_BACK,
    LEFT_BEHIND,
    LEFT_OFF,
    RESYNC,
    USED,
    ContinuousConfig,
    ContinuousInclinationSample,
    Reading,
    Verdict,
    judge_reading,
)
from bha_advisor.twin.survey_qc import check_station
from bha_advisor.units import DEG_PER_RAD
from bha_advisor.well.geometry import MIN_SIN_INCLINATION, interval_rates, min_curvature_step, wrap_angle

MAX_ROWS = 500_000  # regressor rows kept at most (oldest dropped first): bounded memory
MAX_NAMED_REJECTIONS = 1000  # rejected stations named at most (all are counted)
HALF_LOG_TWO_PI = 0.5 * math.log(2.0 * math.pi)
# The note that the physics is not explaining the hole (docs/model.md §7): constant rate weighs
# at least this, or the biases walk at least this (deg/30 m per sqrt(m); a steady formation
# tendency walks < STEADY_BIAS_NOISE), after at least this many scored intervals.
UNEXPLAINED_WEIGHT = 0.8
UNEXPLAINED_BIAS_NOISE = 0.1
STEADY_BIAS_NOISE = 0.03
MIN_INTERVALS_FOR_NOTE = 2
NOT_ASSIMILATED = "kept, interval not assimilated: no bit depth drilled in it"


def log_normal_density(error: float, sigma: float) -> float:
    """log N(error; 0, sigma^2), floored at -LOG_SCORE_CAP (a zero or non-finite sigma)."""
    if not (sigma > 0.0 and math.isfinite(sigma) and math.isfinite(error)):
        return -LOG_SCORE_CAP
    z = error / sigma
    return max(-0.5 * z * z - math.log(sigma) - HALF_LOG_TWO_PI, -LOG_SCORE_CAP)


def mixture(weight: float, a: float, sa: float, b: float, sb: float) -> tuple[float, float]:
    """Mean and sigma of the mixture weight N(a, sa^2) + (1 - weight) N(b, sb^2)."""
    m = weight * a + (1.0 - weight) * b
    var = weight * (sa * sa + (a - m) ** 2) + (1.0 - weight) * (sb * sb + (b - m) ** 2)
    return m, math.sqrt(max(var, 0.0))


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
    # Per survey: the weight of the past in the published average (tuned with the hyperprior's
    # centre on the Volve F-9 A 12 1/4 in alone: 0.5, 0.7, 0.9; tested on the 8 1/2 in).
    average_forgetting: float = 0.9
    # The steering gain the tool's rating implies (rated curvature at full command over the
    # model's at full force; NaN: none). The adaptive estimator's prior is N(it, it^2).
    rated_steering_gain: float = math.nan
    # The tool's rated curvature at 100 % steering ratio (1/m; NaN: none): what the tool-response
    # check (twin/response.py) expects of a command.
    rated_curvature_per_m: float = math.nan
    continuous: ContinuousConfig = field(default_factory=ContinuousConfig)

    def __post_init__(self) -> None:
        if not 0.0 <= self.average_forgetting <= 1.0:
            raise InvalidInputError("average_forgetting", self.average_forgetting, "in [0, 1]")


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
        self.prior = prior_state(self._prior_config())
        self.state = state if state is not None else self.prior
        self.rows: list[Row] = []
        self.floor_m = -math.inf  # deepest bit depth before rows[0]
        self.hindcasts: list[HindcastRecord] = []
        self.reports: list[UpdateReport] = []
        self.last_report: UpdateReport | None = None
        self.stations: list[Station] = []  # the last three accepted stations
        self.rejected_stations: list[tuple[float, str]] = []  # (md, reason) by the survey QC
        self._qc_last: tuple[Station | None, Station | None] = (None, None)  # the last two it accepted
        self.position: tuple[float, float, float] | None = None  # of stations[-1]
        self._path: Path | None = None
        self._deepest = -math.inf
        self._prev_row: Row | None = None
        self._x = self._parameters_in_use()
        self._refresh_covariance()
        # continuous readings: the last kept one, the first of the open interval, what the
        # advisories show (the last reading an update used, the note until the next kept one)
        self.continuous_counts: dict[str, int] = {}
        self.continuous_updates = 0
        self.continuous_used: Reading | None = None
        self.continuous_note: tuple[str, str] = ("", "")  # (kind: "rejected" or "rate", reason)
        self.continuous_note_revision = 0  # changes of the note (a replay compares advisories by it)
        self._c_last: Reading | None = None
        self._c_anchor: Reading | None = None
        self._c_behind = 0  # readings in a row left out as far behind the last kept one
        self._c_nis: list[float] = [0.0, 0.0]  # sum of squared normalised innovations, count
        self._pre_continuous: CalibrationState | None = None  # the state the last survey left
        if self.state.last_station is not None:
            self.stations = [self.state.last_station]
            self._start_path(self.state.last_station)

    # -- state ----------------------------------------------------------------------------

    def _prior_config(self) -> CalibrationConfig:
        """The calibration's configuration with the steering gain's prior from the tool's rating
        (adaptive estimator)."""
        return rated_steering_prior(self.config.calibration, self.config.rated_steering_gain)

    @property
    def x(self) -> tuple[float, float, float, float]:
        """The parameters in use (internal units): calibrated, or the prior when offline."""
        return self._x  # type: ignore[return-value]

    def reset(self) -> None:
        """Back to the prior; the rows and stations are kept."""
        last = self.stations[-1] if self.stations else None
        self.state = replace(self.prior, last_station=last, md_m=last.md_m if last else math.nan)
        self._pre_continuous = None
        self._x = self._parameters_in_use()
        self._refresh_covariance()
        if last is not None:
            self._start_path(last)

    def reconfigure(self, config: TwinConfig) -> None:
        """New mode, look-ahead or filter settings; the state, rows and stations are kept."""
        self.config = config
        self.prior = prior_state(self._prior_config())
        self._pre_continuous = None
        self._x = self._parameters_in_use()
        self._refresh_covariance()
        if self.stations:
            self._start_path(self.stations[-1])

    def _parameters_in_use(self, state: CalibrationState | None = None) -> tuple[float, ...]:
        st = self.state if state is None else state
        return tuple(float(v) for v in (st.mean if self.config.online else self.prior.mean))

    def _refresh_covariance(self) -> None:
        self.reported = (
            tuple(float(v) for v in self.state.values()),
            tuple(float(v) for v in self.state.sigmas()),
        )
        p = self.state.covariance
        self._p = [[float(v) for v in row] for row in p]
        self._q = [float(v) for v in np.diag(self.state.process_per_m(self.config.calibration))]

    @property
    def bias_noise_deg_per_30m_per_sqrt_m(self) -> float:
        """q_hat: the bias process noise in use (adapted, or the configured one)."""
        return self.state.bias_noise_deg_per_30m_per_sqrt_m(self.config.calibration)

    @property
    def adapted_bias_noise(self) -> float:
        """q_hat as the adaptive estimator adapted it (NaN with the fixed estimator)."""
        cfg = self.config.calibration
        return self.state.bias_noise_deg_per_30m_per_sqrt_m(cfg) if cfg.estimator == "adaptive" else math.nan

    @property
    def twin_weight(self) -> float:
        """The twin's weight in the published average (constant rate has 1 minus it)."""
        return self.state.twin_weight()

    def estimator_block(self) -> dict[str, Any]:
        """What the ``calibration`` block of summary.json adds about the estimator: which, q_hat,
        the published average's weights, and the stations the survey QC rejected (md, reason)."""
        w = self.twin_weight
        return {
            "estimator": self.config.calibration.estimator,
            "bias_noise_deg_per_30m_per_sqrt_m": self.bias_noise_deg_per_30m_per_sqrt_m,
            "twin_weight": w,
            "constant_rate_weight": 1.0 - w,
            "physics_note": self.physics_note(),
            "rejected": self.state.rejected,
            "rejected_stations": [{"md_m": md, "reason": why} for md, why in self.rejected_stations],
        }

    def physics_note(self) -> str:
        """In words, when the surveys say the physics is not explaining the hole (``""``: it is):
        the twin's weight in the published projection below 1 - UNEXPLAINED_WEIGHT, or (adaptive)
        the biases walking by UNEXPLAINED_BIAS_NOISE or more; each named with its threshold."""
        w = self.twin_weight
        q = self.bias_noise_deg_per_30m_per_sqrt_m
        if len(self.hindcasts) < MIN_INTERVALS_FOR_NOTE:
            return ""
        parts = []
        if 1.0 - w >= UNEXPLAINED_WEIGHT:
            parts.append(f"the twin weighs {w:.2f} in the published projection, at most "
                         f"{1.0 - UNEXPLAINED_WEIGHT:.2g} (constant rate {1.0 - w:.2f})")
        if self.config.calibration.estimator == "adaptive" and q >= UNEXPLAINED_BIAS_NOISE:
            parts.append(f"the biases walk by {q:.3g} deg/30 m per sqrt(m), at least "
                         f"{UNEXPLAINED_BIAS_NOISE:g} (a steady formation tendency walks < "
                         f"{STEADY_BIAS_NOISE:g}; the twin weighs {w:.2f} in the published projection)")
        if not parts:
            return ""
        return ("the physics is not explaining the hole: " + " and ".join(parts)
                + "; most often the steering is not recorded")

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
        """The rows as columns: depth, stamp, KPhi Phi_b, kw0, ks, KPhi Phi_r."""
        if not self.rows:
            empty = np.zeros(0)
            return empty, np.zeros(0, np.int64), empty, empty, empty, empty
        stamp, depth, kw0, ks, kfb, kfr = zip(*self.rows, strict=True)
        return (np.array(depth, float), np.array(stamp, np.int64), np.array(kfb, float), np.array(kw0, float),
                np.array(ks, float), np.array(kfr, float))

    # -- surveys --------------------------------------------------------------------------

    def _start_path(self, st: Station) -> None:
        self._path = Path(st.md_m, st.inclination_rad, st.azimuth_rad)
        march_rows(self._path, self.rows, self._x, max(self._deepest, st.md_m), self.floor_m)

    def _hindcast(self, prev: Station, new: Station) -> HindcastRecord | None:
        """The four predictors of the interval prev -> new, with their sigmas (docs/model.md §7)."""
        if len(self.stations) < 2 or self.stations[-1] != prev:
            return None
        cfg = self.config.calibration
        base = self._pre_continuous if self._pre_continuous is not None else self.state
        length = new.md_m - prev.md_m
        q_per_m = base.process_per_m(cfg)
        sig_t = cfg.inclination_sigma_rad
        sig_x = cfg.cross_axial_sigma_rad
        az_prev = azimuth_sigma(sig_x, prev.inclination_rad)
        az_new = azimuth_sigma(sig_x, new.inclination_rad)
        preds_i: list[float] = []
        preds_a: list[float] = []
        sigs_i: list[float] = []
        sigs_a: list[float] = []
        for x, cov0 in ((self._parameters_in_use(base), base.covariance_at(prev.md_m, cfg)),
                        (tuple(float(v) for v in self.prior.mean), self.prior.covariance)):
            path = Path(prev.md_m, prev.inclination_rad, prev.azimuth_rad)
            march_rows(path, self.rows, x, new.md_m, self.floor_m)
            if path.md_m < new.md_m:  # no rows at all: nothing to project with
                return None
            preds_i.append(path.inclination_rad)
            preds_a.append(path.azimuth_rad)
            si, sa = path.sigmas(cov0 + q_per_m * (length / 3.0), 0.0, 0.0)
            sigs_i.append(math.sqrt(si * si + 2.0 * sig_t * sig_t))
            sigs_a.append(math.sqrt(sa * sa + az_prev**2 + az_new**2))
        # constant rate: the last interval's rates held, its sigma from the same bias noise, and
        # the noise of the new station
        cr = self.constant_rate(new.md_m, base)
        if cr is None:
            return None
        preds_i.append(cr[0])
        preds_a.append(cr[2])
        sigs_i.append(math.hypot(cr[1], sig_t))
        sigs_a.append(math.hypot(cr[3], az_new))
        # published: the mixture of the twin and constant rate at the weights before this interval
        w = self.state.twin_weight()
        mi, smi = mixture(w, preds_i[0], sigs_i[0], preds_i[2], sigs_i[2])
        a_cr = preds_a[0] + wrap_angle(preds_a[2] - preds_a[0])
        ma, sma = mixture(w, preds_a[0], sigs_a[0], a_cr, sigs_a[2])
        preds_i.append(mi)
        preds_a.append(ma)
        sigs_i.append(smi)
        sigs_a.append(sma)
        return HindcastRecord(
            prev.md_m, new.md_m, new.inclination_rad, new.azimuth_rad, tuple(preds_i), tuple(preds_a),
            tuple(sigs_i), tuple(sigs_a), w, base.bias_noise_deg_per_30m_per_sqrt_m(cfg))

    def _score_average(self, rec: HindcastRecord) -> None:
        """The published average's weights after the interval: forget, then add the log
        likelihood of the twin's and constant rate's errors (inclination and azimuth)."""
        lam = self.config.average_forgetting
        ei, ea = rec.inclination_errors_deg(), rec.azimuth_errors_deg()
        scores = []
        for k, old in ((0, self.state.average_log_score[0]), (2, self.state.average_log_score[1])):
            ll = (log_normal_density(ei[k], rec.inclination_sigmas_rad[k] * DEG_PER_RAD)
                  + log_normal_density(ea[k], rec.azimuth_sigmas_rad[k] * DEG_PER_RAD))
            scores.append(lam * old + ll)
        top = max(scores)
        self.state = replace(self.state, average_log_score=(scores[0] - top, scores[1] - top))

    def _reject(self, new: Station, reason: str) -> UpdateReport:
        """A station the survey QC refused: named and counted; the state is otherwise kept."""
        if len(self.rejected_stations) < MAX_NAMED_REJECTIONS:
            self.rejected_stations.append((new.md_m, reason))
        self.state = replace(self.state, outliers=self.state.outliers + 1, rejected=self.state.rejected + 1)
        last = self.state.last_station
        report = UpdateReport(last.md_m if last is not None else math.nan, new.md_m, "rejected", reason)
        self.reports.append(report)
        self.last_report = report
        return report

    def on_survey(self, new: Station) -> UpdateReport:
        """Check, score, update, restart the bit projection and forget what no interval needs."""
        last, before = (None if s is None else (s.md_m, s.inclination_rad, s.azimuth_rad)
                        for s in self._qc_last)
        problem = check_station(new.md_m, new.inclination_rad, new.azimuth_rad, last, before)
        if problem:
            return self._reject(new, problem)
        self._qc_last = (new, self._qc_last[0])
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
                self._score_average(rec)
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
                # no bit depth (the stamps fallback): the interval's mean inclination
                th = np.where(np.isnan(th), 0.5 * (prev.inclination_rad + new.inclination_rad), th)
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
        self._pre_continuous = None
        self._x = self._parameters_in_use()
        self._refresh_covariance()
        note = self.physics_note() if self.config.online else ""
        if note:
            report = replace(report, reason=f"{report.reason}; {note}" if report.reason else note)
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
        md, stamp = st.md_m, st.stamp_ns
        keep_from = max(len(rows) - 1, 0)  # the last row's span has no end
        for k in range(len(rows) - 1):
            d = rows[k][1]
            reached = d if d > deepest else deepest  # False for NaN: the deepest depth up to row k
            nxt = rows[k + 1]
            d_next = nxt[1]
            end = d_next if d_next > reached else reached  # where row k's span ends
            if end > md or nxt[0] > stamp:
                keep_from = k
                break
            deepest = reached
        self.floor_m = deepest
        del rows[:keep_from]

    # -- continuous readings --------------------------------------------------------------

    def judge_continuous(self, s: ContinuousInclinationSample) -> Verdict:
        """The verdict on one continuous reading (:func:`judge_reading`); nothing is changed."""
        if not (self.config.online and self.config.continuous.mode == "assimilate"):
            return Verdict(LEFT_OFF)
        st = self.stations[-1] if self.stations else None
        survey = None if st is None else (st.md_m, st.inclination_rad, st.azimuth_rad, st.stamp_ns)
        return judge_reading(s, self.config.continuous, self._c_last, survey, self._c_behind)

    def _note_after(self, v: Verdict) -> tuple[str, str]:
        if v.outcome == USED:
            return ("", "")
        if v.outcome == RESYNC:
            return (v.note_kind, v.reason)
        if v.outcome in (LEFT_BEHIND, LEFT_OFF):
            return self.continuous_note
        return (v.note_kind, v.reason)

    def _closes(self, v: Verdict) -> bool:
        """Whether the kept reading of ``v`` closes the open interval."""
        r, a = v.reading, self._c_anchor
        if r is None or a is None or (self.stations and a.md_m < self.stations[-1].md_m):
            return False
        return r.md_m - a.md_m >= self.config.continuous.interval_m

    def continuous_visible(self, v: Verdict) -> bool:
        """Whether taking ``v`` changes what an advisory shows (the calibration, the continuous
        fields or the reasons): the advisor then advises, and a replay block ends before it."""
        return self._note_after(v) != self.continuous_note or self._closes(v)

    def take_continuous(self, v: Verdict) -> None:
        """Take the verdict of :meth:`judge_continuous`: count it, keep the reading, and when it
        closes the open interval, assimilate the interval."""
        counts = self.continuous_counts
        counts[v.outcome] = counts.get(v.outcome, 0) + 1
        if v.azimuth_dropped:
            counts[AZIMUTH_DROPPED] = counts.get(AZIMUTH_DROPPED, 0) + 1
        closes = self._closes(v) and v.outcome == USED
        note = self._note_after(v)
        if note != self.continuous_note:
            self.continuous_note_revision += 1
        self.continuous_note = note
        self._c_behind = self._c_behind + 1 if v.outcome == LEFT_BACK else 0
        r = v.reading
        if r is None:
            return
        self._c_last = r
        if v.outcome == RESYNC:  # a new depth reference: no interval to the old one
            self._c_anchor = r
            return
        if closes and self._c_anchor is not None:
            if not self._assimilate(self._c_anchor, r):
                counts[NOT_ASSIMILATED] = counts.get(NOT_ASSIMILATED, 0) + 1
            self._c_anchor = r
        elif not closes and (self._c_anchor is None or (self.stations and self._c_anchor.md_m
                                                         < self.stations[-1].md_m)):
            self._c_anchor = r

    def _assimilate(self, a: Reading, b: Reading) -> bool:
        """The interval-mean update of the continuous interval a -> b (False: no bit depth in it)."""
        depth, stamp, kfb, kw0, ks, kfr = self._arrays()
        th = np.interp(depth - self.config.chord_offset_m, [a.md_m, b.md_m],
                       [a.inclination_rad, b.inclination_rad])
        reg = interval_regressors(depth, stamp, kfb, kw0 + ks * np.sin(th), kfr, a.md_m, b.md_m,
                                  a.stamp_ns, b.stamp_ns, self.floor_m)
        if reg is None or reg.approximate:  # the stamps' fallback is too loose for metres of hole
            return False
        if self._pre_continuous is None:
            self._pre_continuous = self.state
        state, nis = continuous_update(self.state, a, b, reg, self.config.calibration, self.config.continuous)
        self._c_nis[0] += sum(z * z for z in nis)
        self._c_nis[1] += len(nis)
        self.state = state
        self.continuous_updates += 1
        self.continuous_used = b
        self._x = self._parameters_in_use()
        self._refresh_covariance()
        if self.stations:
            self._start_path(self.stations[-1])
        return True

    def continuous_block(self) -> dict[str, Any]:
        """The ``continuous`` block of summary.json: configuration, readings by verdict, updates,
        and the RMS of the normalised innovations (near 1 when the readings' noise is right)."""
        c = self.config.continuous
        n = self._c_nis[1]
        return {"mode": c.mode, "inclination_sigma_deg": c.inclination_sigma_deg,
                "azimuth_sigma_deg": c.azimuth_sigma_deg, "interval_m": c.interval_m,
                "min_spacing_m": c.min_spacing_m, "spike_deg": c.spike_deg,
                "readings": dict(sorted(self.continuous_counts.items())), "updates": self.continuous_updates,
                "innovation_z_rms": math.sqrt(self._c_nis[0] / n) if n else math.nan}

    # -- projection -----------------------------------------------------------------------

    def constant_rate(self, md_m: float, state: CalibrationState | None = None
                      ) -> tuple[float, float, float, float] | None:
        """The driller's projection to ``md_m`` from the last survey: the last interval's build and
        turn held; (inclination, its sigma, azimuth, its sigma) in rad, the sigmas from the bias
        noise of ``state`` (None: the one in use; docs/model.md §7). None without two stations or
        ahead of the last."""
        if len(self.stations) < 2:
            return None
        before, last = self.stations[-2], self.stations[-1]
        d_prev = last.md_m - before.md_m
        length = md_m - last.md_m
        if not (d_prev > 0.0 and length >= 0.0):
            return None
        cfg = self.config.calibration
        q_b = math.sqrt(float((self.state if state is None else state).process_per_m(cfg)[2, 2]))
        walk = length * length * (d_prev + length) / 3.0
        lead, back = 1.0 + length / d_prev, length / d_prev
        sig_t = cfg.inclination_sigma_rad
        az = [azimuth_sigma(cfg.cross_axial_sigma_rad, s.inclination_rad) for s in (before, last)]
        inc = last.inclination_rad + (last.inclination_rad - before.inclination_rad) / d_prev * length
        azi = last.azimuth_rad + wrap_angle(last.azimuth_rad - before.azimuth_rad) / d_prev * length
        q_a = q_b / max(math.sin(last.inclination_rad), MIN_SIN_INCLINATION)
        # the new station's own noise is not part of a projection: the twin's sigma has none either
        return (min(max(inc, 0.0), math.pi),
                math.sqrt(walk * q_b * q_b + sig_t * sig_t * (lead * lead + back * back)),
                azi % (2.0 * math.pi),
                math.sqrt(walk * q_a * q_a + (lead * az[1]) ** 2 + (back * az[0]) ** 2))

    def published(self, twin: ProjectedStation) -> ProjectedStation:
        """The published projection at ``twin``'s md: the model average of the twin's projected
        station and constant rate at :attr:`twin_weight` (mixture mean and sigma, within plus
        between). The position is the twin's. The twin's station when constant rate has none."""
        cr = self.constant_rate(twin.md_m)
        if cr is None or not math.isfinite(twin.inclination_rad):
            return twin
        w = self.twin_weight
        inc, s_inc = mixture(w, twin.inclination_rad, twin.inclination_sigma_rad, cr[0], cr[1])
        a_cr = twin.azimuth_rad + wrap_angle(cr[2] - twin.azimuth_rad)
        azi, s_azi = mixture(w, twin.azimuth_rad, twin.azimuth_sigma_rad, a_cr, cr[3])
        return twin._replace(inclination_rad=inc, inclination_sigma_rad=s_inc,
                             azimuth_rad=azi % (2.0 * math.pi), azimuth_sigma_rad=s_azi)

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
        ``start`` = (md, inc, azi, tvd, north, east) (:func:`~bha_advisor.twin.projection.station_fields`)."""
        origin: tuple[float, float, float, float, float, float] | None = None
        if start is not None:
            md1, i1, a1, tvd, north, east = start
            origin = (tvd, north, east, md1, i1, a1)
        elif pos0 is not None:
            origin = (pos0[0], pos0[1], pos0[2], st0.md_m, st0.inclination_rad, st0.azimuth_rad)
        return ProjectedStation(*station_fields(
            (path.md_m, path.inclination_rad, path.azimuth_rad, path.s_fb, path.s_w, path.s_len, path.s_fr,
             path.s_inv), st0.md_m, self.state.md_m, sig_i0, sig_a0, self._p, self._q, origin))

    # -- batch support (bha_advisor/twin/batch.py) ------------------------------------------

    def track_rows(
        self, rows: list[Row], bit_md_m: list[float]
    ) -> tuple[list[list[float]], tuple[Path | None, float, Row | None]]:
        """What :meth:`add_row` then :meth:`project` of each row in turn start from; nothing changes.

        Returns the bit path :meth:`project` advances to the bit for each row, as eight columns
        (md, inclination, azimuth, s_fb, s_w, s_len, s_fr, s_inv, already at ``bit_md_m`` when
        that is deeper; empty without a bit path), and the state (path, deepest depth, previous
        row) after all rows but the last, for :meth:`commit_rows`
        (:func:`bha_advisor.twin.projection.track_rows`: the arithmetic of :meth:`add_row`).
        """
        if self._path is None:
            deepest, prev = self._deepest, self._prev_row
            for row in rows[:-1]:
                deepest = _deepen(None, self._x, deepest, prev, row)
                prev = row
            return [[] for _ in range(8)], (None, deepest, prev)
        cols, after = track_rows(self._path, rows, bit_md_m, self._x, self._deepest, self._prev_row)
        return cols, after if after is not None else (self._path, self._deepest, self._prev_row)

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
        """The covariance and the random walk per metre of the sigmas, plain floats
        (:func:`~bha_advisor.twin.projection.quad`)."""
        return self._p, self._q

    def projection_start(self) -> tuple[Station, float, float, tuple[float, float, float] | None, float]:
        """What :meth:`project` starts from: the station, its sigmas, its position, the state's md."""
        cfg = self.config.calibration
        st0 = self.stations[-1]
        return (st0, cfg.inclination_sigma_rad, azimuth_sigma(cfg.cross_axial_sigma_rad, st0.inclination_rad),
                self.position, self.state.md_m)


def continuous_update(state: CalibrationState, a: Reading, b: Reading, reg: IntervalRegressors,
                      cfg: CalibrationConfig, ccfg: ContinuousConfig) -> tuple[CalibrationState, list[float]]:
    """The interval-mean update of one continuous interval a -> b (docs/model.md §7): both rows
    when both readings have an azimuth, else the build row alone; R from the readings' own noise.

    Every filter of the adaptive bank is updated and scored (so the readings inform q_hat), and
    the gravity gain kept in range, as for a survey; the fixed estimator takes the update
    ungated (the spike check is the readings' gate). The state's md moves to b; the survey
    chain (last station, update counts, history) is left as it is. Returns the new state and
    the selected filter's normalised innovations.
    """
    length = b.md_m - a.md_m
    h = design(reg)
    sig = math.sqrt(2.0) / length
    if a.azimuth_rad == a.azimuth_rad and b.azimuth_rad == b.azimuth_rad:
        z = np.array(interval_rates(a.md_m, a.inclination_rad, a.azimuth_rad, b.md_m, b.inclination_rad,
                                    b.azimuth_rad, SMALL_INCLINATION_RAD))
        r = np.diag([(sig * ccfg.inclination_sigma_rad) ** 2, (sig * ccfg.cross_axial_sigma_rad) ** 2])
    else:
        h = h[:1]
        z = np.array([(b.inclination_rad - a.inclination_rad) / length])
        r = np.array([[(sig * ccfg.inclination_sigma_rad) ** 2]])
    grow = max(a.md_m - state.md_m, 0.0) if math.isfinite(state.md_m) else 0.0
    if cfg.estimator == "adaptive":
        bank = state.bank if state.bank is not None else new_bank(state.mean, state.covariance, cfg)
        means = np.empty_like(bank.means)
        covs = np.empty_like(bank.covariances)
        ll = bank.log_likelihood.copy()
        nis: list[float] = []
        for j in range(bank.q_deg_per_30m_per_sqrt_m.size):
            q = cfg.process_per_m(float(bank.q_deg_per_30m_per_sqrt_m[j]))
            x1, p1, nu, s, lj = interval_mean_update(bank.means[j], bank.covariances[j] + q * grow, q, length,
                                                     h, z, r)
            means[j], _ = clip_gravity_gain(x1, p1)
            covs[j] = p1
            ll[j] += lj if math.isfinite(lj) else -LOG_SCORE_CAP
            if j == bank.selected:
                nis = [float(nu[k] / math.sqrt(s[k, k])) for k in range(nu.size)]
        sel = int(np.argmax(ll + cfg.log_hyperprior(bank.q_deg_per_30m_per_sqrt_m)))
        new = FilterBank(bank.q_deg_per_30m_per_sqrt_m, means, covs, ll, sel)
        return replace(state, mean=means[sel], covariance=covs[sel], md_m=b.md_m, bank=new), nis
    q = state.process_per_m(cfg)
    x1, p1, nu, s, _ = interval_mean_update(state.mean, state.covariance_at(a.md_m, cfg), q, length, h, z, r)
    return (replace(state, mean=x1, covariance=p1, md_m=b.md_m),
            [float(nu[k] / math.sqrt(s[k, k])) for k in range(nu.size)])
