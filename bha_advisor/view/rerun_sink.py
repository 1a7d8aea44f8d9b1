"""The Rerun view of the advisor: a thin sink with named entity paths and a saved blueprint.

Advisories are buffered and sent in columns (``send_columns``) on :meth:`RerunSink.flush`,
so a replay of thousands of advisories costs a few calls, and the live node flushes from a
background thread (:class:`LiveRerun`) so that Rerun can never slow or stop it.

Timelines: ``md`` (sequence, the bit's measured depth in millimetres; the survey md when
the bit depth is unknown) and ``time`` (timestamp, the advisory stamp).
"""

from __future__ import annotations

import math
import queue
import socket
import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from urllib.parse import urlparse

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from bha_advisor.model.dimensional import StationaryModel, region_of
from bha_advisor.model.stationary import solve_dimensionless
from bha_advisor.twin.advisor import Advisory, Status
from bha_advisor.units import DEG_PER_RAD, N_PER_KN
from bha_advisor.well.survey import minimum_curvature

APP_ID = "bha_advisor"
MM_PER_M = 1000  # the md timeline counts millimetres
NS_PER_S = 1_000_000_000

# Entity paths (one constant per thing drawn).
WOB = "inputs/wob_kn"
FORCE = "inputs/force_kn"
FORCE_MAX = "inputs/force_limit_plus_kn"
FORCE_MIN = "inputs/force_limit_minus_kn"
BUILD_PREDICTED = "curvature/predicted_deg_per_30m"
BUILD_MIN = "curvature/achievable_min_deg_per_30m"
BUILD_MAX = "curvature/achievable_max_deg_per_30m"
BUILD_MEASURED = "curvature/measured_deg_per_30m"
BUILD_TARGET = "curvature/target_deg_per_30m"
TILT = "bit/tilt_deg"
OVERGAUGE = "bit/overgauge_x1000"
SECTION_SURVEYED = "well/vertical_section/surveyed"
SECTION_AHEAD = "well/vertical_section/projected"
PATH_SURVEYED = "well/path3d/surveyed"
PATH_AHEAD = "well/path3d/projected"
MAP_IMAGE = "tendency/regions"
MAP_POINT = "tendency/operating_point"
LOG = "advisories/log"
SCALAR_ENTITIES = (
    WOB,
    FORCE,
    FORCE_MAX,
    FORCE_MIN,
    BUILD_PREDICTED,
    BUILD_MIN,
    BUILD_MAX,
    BUILD_TARGET,
    TILT,
    OVERGAUGE,
)

PROJECTION_AHEAD_M = 100.0  # m drawn ahead of the bit along the predicted curvature
PROJECTION_STEP_M = 5.0
MAP_SIZE = 160  # pixels per side of the tendency map
MAP_K1 = (0.0, 0.4)  # k1 axis (Table 5 range)
MAP_LOG_ETA_PSI = (-1.0, 3.0)  # log10(eta Psi) axis, 0.1 to 1000
REGION_COLORS = np.array(
    [[90, 90, 90], [46, 139, 87], [70, 130, 180], [205, 92, 92], [218, 165, 32]], dtype=np.uint8
)  # boundary, I, II, III, IV
LEVEL: dict[Status, str] = {  # Rerun's TextLogLevel values
    Status.OK: "INFO",
    Status.WARN: "WARN",
    Status.ERROR: "ERROR",
}


def _series(origin: str, name: str) -> rrb.TimeSeriesView:
    """A time series over the whole recording (not a window around the time cursor)."""
    whole = rrb.TimeRange(start=rrb.TimeRangeBoundary.infinite(), end=rrb.TimeRangeBoundary.infinite())
    return rrb.TimeSeriesView(
        origin=origin,
        name=name,
        axis_x=rrb.TimeAxis(view_range=whole),
        time_ranges=[
            rrb.VisibleTimeRange(
                "md", start=rrb.TimeRangeBoundary.infinite(), end=rrb.TimeRangeBoundary.infinite()
            ),
            rrb.VisibleTimeRange(
                "time", start=rrb.TimeRangeBoundary.infinite(), end=rrb.TimeRangeBoundary.infinite()
            ),
        ],
    )


def blueprint() -> rrb.Blueprint:
    """The saved layout: inputs, curvature and bit over depth; the well; the map; the log."""
    return rrb.Blueprint(
        rrb.Vertical(
            rrb.Horizontal(
                _series("inputs", "WOB and RSS force (kN), with actuator limits"),
                _series("curvature", "Build rate (deg/30 m): predicted, achievable band, surveys, target"),
                _series("bit", "Bit tilt (deg) and overgauge (x1000)"),
            ),
            rrb.Horizontal(
                rrb.Spatial2DView(
                    origin="well/vertical_section",
                    name="Vertical section (TVD down, m): surveyed blue, projected orange",
                ),
                rrb.Spatial3DView(origin="well/path3d", name="Well path (N, E, -TVD)"),
                rrb.Spatial2DView(
                    origin="tendency", name="Regions: green I, blue II, red III, gold IV (k1 ->, eta Psi up)"
                ),
                rrb.TextLogView(origin="advisories", name="Advisory log"),
            ),
            row_shares=[3, 2],
        ),
        rrb.TimePanel(timeline="md"),
        collapse_panels=True,
    )


def _md_of(a: Advisory) -> float:
    i = a.inputs
    if i.wob is not None and math.isfinite(i.wob.bit_depth_m):
        return i.wob.bit_depth_m
    return i.survey.md_m if i.survey is not None else 0.0


def tendency_map(model: StationaryModel) -> np.ndarray:
    """RGB image of the regions I-IV over (k1, eta Psi) for the model's other parameters.

    The region is the sign pair of d(kappa)/d(Phi) and d(kappa)/d(sin theta_m) (thesis §3.1),
    computed with the model's own formulation and upper condition; k2, k4 and the actuator
    keep their proportions of the rest of the assembly.
    """
    k1 = np.linspace(*MAP_K1, MAP_SIZE + 1)[1:][None, :]
    eta_psi = 10 ** np.linspace(MAP_LOG_ETA_PSI[1], MAP_LOG_ETA_PSI[0], MAP_SIZE)[:, None]
    rest = 1.0 - model.k1
    k2 = model.k2 / rest * (1.0 - k1)
    k4 = model.k4 / rest * (1.0 - k1)
    k3 = 1.0 - k1 - k2 - k4
    lam = k4 + (model.lam - model.k4) / model.k3 * k3
    pi_c = eta_psi / model.eta * model.upsilon
    first = model.assembly.first_stabilizer

    def kappa(phi: float, theta: float) -> np.ndarray:
        sol = solve_dimensionless(k1, k2, k3, k4, lam, model.eta, model.chi, pi_c, model.upsilon, phi, theta,
                                  upper=model.upper, formulation=model.formulation, first_stabilizer=first)
        return np.asarray(sol.kappa)

    by_phi = kappa(1.0, 0.0)  # the force term alone: sign of C_Phi,kappa
    by_sin = kappa(0.0, math.pi / 2)  # the gravity term alone: sign of C_w,kappa
    return REGION_COLORS[region_of(by_phi, by_sin)]


def map_pixel(model: StationaryModel, pi_c: float) -> tuple[float, float]:
    """Pixel (x, y) of the operating point (k1, eta Psi) on the tendency map."""
    x = (model.k1 - MAP_K1[0]) / (MAP_K1[1] - MAP_K1[0]) * MAP_SIZE
    eta_psi = max(model.eta * pi_c / model.upsilon, 10 ** MAP_LOG_ETA_PSI[0])
    y = (MAP_LOG_ETA_PSI[1] - math.log10(eta_psi)) / (MAP_LOG_ETA_PSI[1] - MAP_LOG_ETA_PSI[0]) * MAP_SIZE
    return x, min(max(y, 0.0), float(MAP_SIZE))


@dataclass
class _Buffer:
    md: list[int] = field(default_factory=list)
    t: list[float] = field(default_factory=list)
    values: dict[str, list[float]] = field(default_factory=lambda: {e: [] for e in SCALAR_ENTITIES})
    map_points: list[tuple[float, float]] = field(default_factory=list)
    log_md: list[int] = field(default_factory=list)
    log_t: list[float] = field(default_factory=list)
    log_text: list[str] = field(default_factory=list)
    log_level: list[str] = field(default_factory=list)


class RerunSink:
    """Turns advisories into a Rerun recording (file or viewer). Not thread-safe: one writer.

    Args:
        model: The model in use (limits, tendency map).
        recording: A RecordingStream already connected or saving.
    """

    def __init__(self, model: StationaryModel, recording: rr.RecordingStream) -> None:
        self.rec = recording
        self.model = model
        self._buf = _Buffer()
        self._last_reasons: tuple[str, ...] | None = None
        self._surveys: list[tuple[float, float, float]] = []  # md, inc, azi
        self._measured: list[tuple[int, float, float]] = []
        self.rows = 0
        self._log_static()

    @classmethod
    def to_file(cls, model: StationaryModel, path: str | Path, recording_id: str = "replay") -> RerunSink:
        rec = rr.RecordingStream(APP_ID, recording_id=recording_id)
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        rec.save(str(path), default_blueprint=blueprint())
        return cls(model, rec)

    def _log_static(self) -> None:
        r = self.rec
        grey, blue, red, green = [150, 150, 150], [31, 119, 180], [214, 39, 40], [44, 160, 44]
        styles = {
            WOB: ("WOB", [255, 127, 14]),
            FORCE: ("RSS force", blue),
            FORCE_MAX: ("+F max", grey),
            FORCE_MIN: ("-F max", grey),
            BUILD_PREDICTED: ("predicted", blue),
            BUILD_MIN: ("achievable min", grey),
            BUILD_MAX: ("achievable max", grey),
            BUILD_TARGET: ("target", green),
            TILT: ("bit tilt", [148, 103, 189]),
            OVERGAUGE: ("overgauge x1000", [140, 86, 75]),
        }
        for entity, (name, color) in styles.items():
            r.log(entity, rr.SeriesLines(colors=[color], names=[name], widths=[2.0]), static=True)
        r.log(
            BUILD_MEASURED,
            rr.SeriesPoints(colors=[red], names=["measured (surveys)"], marker_sizes=[5.0]),
            static=True,
        )
        r.log(MAP_IMAGE, rr.Image(tendency_map(self.model)), static=True)

    def add(self, a: Advisory) -> None:
        """Buffer one advisory (sent at the next flush)."""
        b = self._buf
        md = round(_md_of(a) * MM_PER_M)
        t = a.stamp_ns / NS_PER_S
        p, s, i = a.prediction, a.steering, a.inputs
        nan = math.nan
        fmax = a.actuator_force_max_n / N_PER_KN
        b.md.append(md)
        b.t.append(t)
        v = b.values
        v[WOB].append(i.wob.wob_n / N_PER_KN if i.wob else nan)
        v[FORCE].append(i.steering.force_n / N_PER_KN if i.steering else nan)
        v[FORCE_MAX].append(fmax)
        v[FORCE_MIN].append(-fmax)
        v[BUILD_PREDICTED].append(p.build_rate_deg_per_30m if p else nan)
        v[BUILD_MIN].append(s.achievable_min_deg_per_30m if s else nan)
        v[BUILD_MAX].append(s.achievable_max_deg_per_30m if s else nan)
        v[BUILD_TARGET].append(a.target_build_rate_deg_per_30m)
        v[TILT].append(p.bit_tilt_rad * DEG_PER_RAD if p else nan)
        v[OVERGAUGE].append(p.overgauge * 1000.0 if p else nan)
        b.map_points.append(map_pixel(self.model, p.dimensionless.pi_c) if p else (nan, nan))
        if a.reasons != self._last_reasons:
            self._last_reasons = a.reasons
            text = "; ".join(a.reasons) if a.reasons else "all inputs valid"
            if s is not None:
                text = (
                    f"command {s.force_n / N_PER_KN:+.2f} kN for {a.target_build_rate_deg_per_30m:+.2f} "
                    f"deg/30 m ({'clamped' if s.clamped else 'reachable'}); " + text
                )
            b.log_md.append(md)
            b.log_t.append(t)
            b.log_text.append(f"[{a.status.name}] {text}")
            b.log_level.append(LEVEL[a.status])
        if i.survey is not None and (not self._surveys or i.survey.md_m > self._surveys[-1][0]):
            self._surveys.append((i.survey.md_m, i.survey.inclination_rad, i.survey.azimuth_rad))
            if math.isfinite(a.measured_build_rate_deg_per_30m):
                self._measured.append((round(i.survey.md_m * MM_PER_M), t, a.measured_build_rate_deg_per_30m))
            self._log_path(md, t, p.curvature_per_m if p else 0.0)
        self.rows += 1

    def _log_path(self, md: int, t: float, curvature_per_m: float) -> None:
        if len(self._surveys) < 2:
            return
        mds, incs, azis = (np.array(x) for x in zip(*self._surveys, strict=True))
        path = minimum_curvature(mds, incs, azis)
        ahead_md = mds[-1] + np.arange(0.0, PROJECTION_AHEAD_M + 1e-9, PROJECTION_STEP_M)
        ahead_inc = np.clip(incs[-1] + curvature_per_m * (ahead_md - mds[-1]), 0.0, math.pi * 0.999)
        ahead = minimum_curvature(
            ahead_md,
            ahead_inc,
            np.full_like(ahead_md, azis[-1]),
            tie_in=(path.tvd_m[-1], path.north_m[-1], path.east_m[-1]),
        )
        az = azis[-1]  # vertical section along the current azimuth

        def vs(p: Any) -> np.ndarray:
            return np.column_stack([p.north_m * math.cos(az) + p.east_m * math.sin(az), p.tvd_m])

        def xyz(p: Any) -> np.ndarray:
            return np.column_stack([p.north_m, p.east_m, -p.tvd_m])

        r = self.rec
        r.set_time("md", sequence=md)
        r.set_time("time", timestamp=t)
        r.log(SECTION_SURVEYED, rr.LineStrips2D([vs(path)], colors=[[31, 119, 180]], radii=[0.8]))
        r.log(SECTION_AHEAD, rr.LineStrips2D([vs(ahead)], colors=[[255, 127, 14]], radii=[0.8]))
        r.log(PATH_SURVEYED, rr.LineStrips3D([xyz(path)], colors=[[31, 119, 180]], radii=[0.8]))
        r.log(PATH_AHEAD, rr.LineStrips3D([xyz(ahead)], colors=[[255, 127, 14]], radii=[0.8]))

    def flush(self) -> None:
        """Send everything buffered since the last flush."""
        b = self._buf
        if b.md:
            idx = [rr.TimeColumn("md", sequence=b.md), rr.TimeColumn("time", timestamp=b.t)]
            for entity, values in b.values.items():
                self.rec.send_columns(entity, indexes=idx, columns=rr.Scalars.columns(scalars=values))
            pts = np.array(b.map_points, dtype=float)
            self.rec.send_columns(
                MAP_POINT,
                indexes=idx,
                columns=rr.Points2D.columns(
                    positions=pts,
                    radii=np.full(len(pts), 3.0),
                    colors=np.tile([255, 255, 255], (len(pts), 1)),
                ),
            )
        if b.log_md:
            self.rec.send_columns(
                LOG,
                indexes=[rr.TimeColumn("md", sequence=b.log_md), rr.TimeColumn("time", timestamp=b.log_t)],
                columns=rr.TextLog.columns(text=b.log_text, level=b.log_level),
            )
        if self._measured:
            md, t, v = zip(*self._measured, strict=True)
            self.rec.send_columns(
                BUILD_MEASURED,
                indexes=[rr.TimeColumn("md", sequence=md), rr.TimeColumn("time", timestamp=t)],
                columns=rr.Scalars.columns(scalars=v),
            )
            self._measured = []
        self._buf = _Buffer()

    def close(self) -> None:
        self.flush()
        self.rec.flush()
        self.rec.disconnect()


VIEWER_PROBE_TIMEOUT_S = 2.0


def probe_viewer(url: str) -> None:
    """Raise ConnectionError unless something listens at the URL's host and port."""
    parsed = urlparse(url.replace("rerun+", "", 1))
    host, port = parsed.hostname or "127.0.0.1", parsed.port or 9876
    try:
        socket.create_connection((host, port), timeout=VIEWER_PROBE_TIMEOUT_S).close()
    except OSError as exc:
        raise ConnectionError(f"no Rerun viewer listening at {host}:{port} ({exc.strerror or exc})") from None


class LiveRerun:
    """Rerun for the live node: a bounded queue and a background thread.

    ``submit`` never blocks: when the queue is full the advisory is dropped and counted.
    Any Rerun failure is reported once through ``warn`` and disables the sink; the node
    carries on.
    """

    QUEUE_DEPTH = 10000
    FLUSH_PERIOD_S = 0.5

    def __init__(self, model: StationaryModel, mode: str, target: str, warn: Callable[[str], None]) -> None:
        self._q: queue.Queue[Advisory | StationaryModel | None] = queue.Queue(self.QUEUE_DEPTH)
        self._warn = warn
        self.dropped = 0
        self.failed = False
        self._sink: RerunSink | None = None
        self._thread = threading.Thread(
            target=self._run, args=(model, mode, target), daemon=True, name="rerun-sink"
        )
        self._thread.start()

    def submit(self, item: Advisory | StationaryModel) -> None:
        if self.failed:
            return
        try:
            self._q.put_nowait(item)
        except queue.Full:
            self.dropped += 1

    def _run(self, model: StationaryModel, mode: str, target: str) -> None:
        try:
            rec = rr.RecordingStream(APP_ID, recording_id="live")
            if mode == "connect":
                probe_viewer(target)
                rec.connect_grpc(target, default_blueprint=blueprint())
            else:
                Path(target).parent.mkdir(parents=True, exist_ok=True)
                rec.save(target, default_blueprint=blueprint())
            self._sink = RerunSink(model, rec)
            while True:
                try:
                    item = self._q.get(timeout=self.FLUSH_PERIOD_S)
                except queue.Empty:
                    self._sink.flush()
                    continue
                if item is None:
                    break
                if isinstance(item, StationaryModel):
                    self._sink.flush()
                    self._sink.model = item
                    continue
                self._sink.add(item)
                if self._q.empty():
                    self._sink.flush()
            self._sink.close()
        except Exception as exc:  # Rerun must never take the node down
            self.failed = True
            self._warn(f"rerun {mode} {target!r} failed, live view disabled: {type(exc).__name__}: {exc}")

    def close(self, timeout_s: float = 5.0) -> None:
        if self._thread.is_alive():
            try:
                self._q.put(None, timeout=timeout_s)
            except queue.Full:
                pass
            self._thread.join(timeout_s)
