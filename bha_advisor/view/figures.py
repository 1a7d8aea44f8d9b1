"""The thesis's parametric figures, reproduced from the model: SVG, PNG and JSON per figure.

``write_figures(out_dir)`` draws each figure at the parameters of its caption, the thesis
and the consistent formulation side by side (docs/model.md §3), titled with the figure number
(the title wrapped to the figure's width), its panels lettered (a), (b), ... in reading order,
and writes it as SVG (vector, for a paper) and as a PNG at :data:`DPI`, with the numbers behind
it as JSON beside them, and ``figures.json``: every figure of the list with its files, and
each figure not reproduced with the reason (:data:`NOT_DONE`). The tendency regions I-IV have
one colour table and one legend in every figure that draws them (Fig. 25, 26 and 31): the
colours of :data:`~bha_advisor.view.tendency_image.REGION_COLORS`, the ones Rerun draws.

Part III (a BHA without RSS, Φ = 0) uses the general solve with the first stabilizer at k1 and
the rest of the beam split as the RSS geometry (k4 = k2, Λ = k2 + k3/2); with Φ = 0 only k1
matters. Where a caption does not state a value (the curve family of Fig. 20-23, k2 of
Fig. 25/26), the value used is in the JSON and in the panel's legend.

Done: Fig. 19-29, 31-34, F.1 and G.1-G.3; not done: Fig. 30 (see :data:`NOT_DONE`).
Fig. 27/28 and G.1/G.2 scale dκ/dΦ and dκ/d(sin θm) by Υ·C_Υ,κ of (131) (blocked) or (G.2)
(free), the thesis's normalisation (exact for its formulation; applied unchanged to the
consistent one); Fig. 29 and G.3 draw C_Υ,κ itself.
"""

from __future__ import annotations

import io
import json
import math
import textwrap
from collections.abc import Callable
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from bha_advisor.model.coefficients import FORMULATIONS
from bha_advisor.model.stationary import solve_dimensionless
from bha_advisor.params.config import CASE_STUDY_CONFIG, load_config
from bha_advisor.units import N_PER_KN, N_PER_TONNE_FORCE
from bha_advisor.view.output import write_png, write_readable

FORMS = ("thesis", "consistent")  # left, right
DPI = 200  # the PNGs' resolution (dots per inch); the SVGs are vector
FORMATS = ("svg", "png")  # every figure is written in each
INDEX_NAME = "figures.json"  # the list: each figure's files, each figure not reproduced and why
PANEL_WIDTH_IN, PANEL_HEIGHT_IN = 5.2, 4.0  # inches per panel
TITLE_FONT_PT = 11.0  # the figure title
PANEL_TITLE_FONT_PT = 9.0
TITLE_CHAR_WIDTH_EM = 0.6  # a wide character of the title font, in em: the wrap width is kept under it
UPPERS = ("blocked", "free")
# Part III caption parameters (Fig. 20-24, F.1)
CHI, ETA, UPSILON, PI_C, THETA_M = 1.0, 50.0, 100.0, 25.0, math.pi / 4
BHA_LENGTH_M = 6.0  # "given for a BHA length ell = 6 m"
K1 = np.linspace(0.005, 0.6, 400)
LOG_ETA_PSI = np.linspace(-1.0, 4.0, 300)
RSS_K2 = 0.15  # k2 of the region maps (Fig. 25/26 do not state it; the boundaries do not depend on it)
FAMILIES: dict[str, tuple[str, tuple[float, ...]]] = {  # figure -> (parameter, values drawn)
    "20": ("pi_c", (5.0, 10.0, 25.0, 50.0, 100.0)),
    "21": ("upsilon", (25.0, 50.0, 100.0, 200.0, 400.0)),
    "22": ("eta", (10.0, 25.0, 50.0, 100.0, 200.0)),
    "23": ("chi", (0.1, 1.0, 5.0, 10.0, 50.0)),
}
CASE_WOB_T = np.linspace(11.0, 20.0, 91)  # t, Fig. 32 abscissa
CASE_FORCES_KN = (0.0, 2.5, 5.0, 7.5)
CASE_THETA_M = math.pi / 8
CASE_WOB_FIG34_T = 17.5


def no_rss_geometry(k1: Any) -> tuple[Any, Any, Any, Any]:
    """k2, k3, k4, Λ of the beam beyond the first stabilizer (RSS proportions; irrelevant at Φ = 0)."""
    rest = 1.0 - np.asarray(k1, dtype=float)
    return rest / 4, rest / 2, rest / 4, rest / 2


def rss_geometry(k1: Any, k2: float) -> tuple[Any, Any, Any, Any]:
    """k2, k3, k4, Λ of the RSS geometry k4 = k2, Λ = k2 + k3/2."""
    k1 = np.asarray(k1, dtype=float)
    k3 = 1.0 - k1 - 2 * k2
    return np.full_like(k1, k2), k3, np.full_like(k1, k2), k2 + k3 / 2


def kappa_no_rss(
    k1: Any,
    *,
    eta: Any = ETA,
    chi: Any = CHI,
    upsilon: Any = UPSILON,
    pi_c: Any = PI_C,
    theta_m: float = THETA_M,
    upper: str = "blocked",
    formulation: str = "thesis",
) -> np.ndarray:
    """Dimensionless curvature κ (and β) of the BHA without RSS (Φ = 0)."""
    k2, k3, k4, lam = no_rss_geometry(k1)
    sol = solve_dimensionless(
        k1, k2, k3, k4, lam, eta, chi, pi_c, upsilon, 0.0, theta_m, upper=upper, formulation=formulation
    )
    return np.asarray(sol.kappa)


def beta_no_rss(
    k1: Any, *, pi_c: Any = PI_C, upsilon: Any = UPSILON, upper: str = "blocked", formulation: str = "thesis"
) -> np.ndarray:
    k2, k3, k4, lam = no_rss_geometry(k1)
    sol = solve_dimensionless(
        k1, k2, k3, k4, lam, ETA, CHI, pi_c, upsilon, 0.0, THETA_M, upper=upper, formulation=formulation
    )
    return np.asarray(sol.beta)


def hold_eta_psi(k1: Any, upper: str) -> np.ndarray:
    """The closed-form holding line ηΨ(k1) at Φ = 0: (80) blocked, (82) free."""
    k = np.asarray(k1, dtype=float)
    if upper == "blocked":
        return np.asarray(6 * (k**3 + 3 * k**2 + 3 * k - 1) / (k**2 * (3 * k - 1)))
    return np.asarray(-6 * (k**2 + 3 * k - 1) / (k**2 * (k**2 - 3 * k + 1)))


def force_hold_eta_psi(k1: Any) -> np.ndarray:
    """The C_Φ,κ = 0 line ηΨ = 6/k1² ((119) corrected, = (121); docs/model.md §4)."""
    return np.asarray(6.0 / np.asarray(k1, dtype=float) ** 2)


def sign_map(upper: str, formulation: str) -> np.ndarray:
    """sign κ(Φ = 0) over (LOG_ETA_PSI rows, K1 columns) (Fig. 19)."""
    eta_psi = 10 ** LOG_ETA_PSI[:, None]
    kap = kappa_no_rss(K1[None, :], pi_c=eta_psi * UPSILON / ETA, upper=upper, formulation=formulation)
    return np.asarray(np.sign(kap))


def unit_responses(
    k2: float, log_eta_psi: np.ndarray, upper: str, formulation: str
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """k1 (one row), ηΨ (one column), κ at (Φ = 1, θm = 0) and κ at (Φ = 0, θm = π/2).

    Over (``log_eta_psi`` rows, k1 < 1 - 2 k2 columns) of the RSS geometry: the responses to
    the force and to gravity whose signs and scaled values Fig. 25-29 draw.
    """
    k1 = K1[K1 < 1.0 - 2 * k2 - 1e-3][None, :]
    eta_psi = 10 ** log_eta_psi[:, None]
    g = rss_geometry(k1, k2)
    pi_c = eta_psi * UPSILON / ETA

    def kap(phi: float, theta: float) -> np.ndarray:
        return np.asarray(
            solve_dimensionless(
                k1, *g, ETA, CHI, pi_c, UPSILON, phi, theta, upper=upper, formulation=formulation
            ).kappa
        )

    return k1, eta_psi, kap(1.0, 0.0), kap(0.0, math.pi / 2)


def coefficient_signs(upper: str, formulation: str, k2: float = RSS_K2) -> tuple[np.ndarray, np.ndarray]:
    """sign C_Φ,κ and sign C_w,κ over (LOG_ETA_PSI, k1 < 1 - 2 k2) (Fig. 25/26)."""
    _, _, force, gravity = unit_responses(k2, LOG_ETA_PSI, upper, formulation)
    return np.sign(force), np.sign(gravity)


@dataclass(frozen=True)
class FigureOutput:
    """One reproduced figure: its SVG, its PNG and the JSON of its numbers."""

    number: str
    png: Path
    data: Path
    svg: Path


def wrap_title(title: str, width_in: float, font_pt: float = TITLE_FONT_PT) -> str:
    """The title broken into lines that fit ``width_in`` inches at ``font_pt`` points."""
    chars = int(width_in * 72.0 / (font_pt * TITLE_CHAR_WIDTH_EM))
    return textwrap.fill(title, width=max(chars, 20))


def _figure(rows: int, cols: int, title: str) -> tuple[Any, Any]:
    from matplotlib.figure import Figure

    width_in = PANEL_WIDTH_IN * cols
    fig = Figure(figsize=(width_in, PANEL_HEIGHT_IN * rows), layout="constrained")
    axes = np.atleast_2d(fig.subplots(rows, cols, squeeze=False))
    fig.suptitle(wrap_title(title, width_in), fontsize=TITLE_FONT_PT)
    return fig, axes


def letter(index: int) -> str:
    """The panel letter of the ``index``-th panel in reading order (row by row): (a), (b), ..."""
    return f"({chr(ord('a') + index)})"


def _panel(axes: Any, r: int, c: int) -> str:
    """The letter of panel (row r, column c) of ``axes``."""
    return letter(r * axes.shape[1] + c)


def region_colormap() -> Any:
    """The regions' colours (boundary, I-IV) as a matplotlib colormap indexed by region 0-4."""
    from matplotlib.colors import ListedColormap

    from bha_advisor.view.tendency_image import REGION_COLORS

    return ListedColormap(REGION_COLORS / 255.0, name="regions")


def region_legend(fig: Any) -> Any:
    """The one legend of the regions: below the panels, outside the data."""
    from matplotlib.patches import Patch

    from bha_advisor.model.tendency import REGION_NAMES
    from bha_advisor.view.tendency_image import REGION_COLORS

    handles = [Patch(color=REGION_COLORS[r] / 255.0, label=REGION_NAMES[r]) for r in range(len(REGION_NAMES))]
    return fig.legend(handles=handles, loc="outside lower center", ncols=len(handles), fontsize=8,
                      title="tendency region (signs of C_Φ,κ and C_w,κ)", title_fontsize=8)


def _draw_regions(ax: Any, k1: np.ndarray, log_eta_psi: np.ndarray, region: np.ndarray) -> None:
    """A region map (0-4 over log_eta_psi rows, k1 columns) in the one colour table."""
    ax.pcolormesh(k1, log_eta_psi, region, cmap=region_colormap(), vmin=-0.5, vmax=4.5, shading="nearest",
                  rasterized=True)


def _labels(
    ax: Any, title: str, xlabel: str, ylabel: str, *, legend: bool = False, grid: bool = False
) -> None:
    """A panel's title and axis labels, and its legend and grid where it has them."""
    ax.set_title(title, fontsize=PANEL_TITLE_FONT_PT)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if legend:
        ax.legend(fontsize=7)
    if grid:
        ax.grid(True, alpha=0.3)


def _hold_panel(ax: Any, k1: np.ndarray, upper: str, fmt: str, lw: float, title: str) -> None:
    """A (k1, log10 ηΨ) panel: the closed-form holding line of ``upper``, the axis range, the labels."""
    with np.errstate(all="ignore"):
        h = hold_eta_psi(k1, upper)
    ax.plot(k1, np.log10(np.where(h > 0, h, np.nan)), fmt, lw=lw)
    ax.set_ylim(LOG_ETA_PSI[0], LOG_ETA_PSI[-1])
    _labels(ax, title, "k1", "log10 ηΨ")


def _write(out: Path, number: str, fig: Any, data: dict[str, Any]) -> FigureOutput:
    png, svg, js = out / f"fig_{number}.png", out / f"fig_{number}.svg", out / f"fig_{number}.json"
    write_png(fig, png, DPI)
    buf = io.BytesIO()
    fig.savefig(buf, format="svg", dpi=DPI, metadata={"Date": None})  # maps rasterized at DPI; no date
    write_readable(svg, buf.getvalue())
    write_readable(js, json.dumps({"figure": number, "dpi": DPI, **data}, allow_nan=True).encode())
    return FigureOutput(number, png, js, svg)


def fig19(out: Path) -> FigureOutput:
    fig, axes = _figure(
        2, 2, "Fig. 19: sign of κ at Φ = 0 in (k1, ηΨ); blue build, red drop; dashed: (80) blocked, (82) free"
    )
    data: dict[str, Any] = {"k1": K1.tolist(), "log10_eta_psi": LOG_ETA_PSI.tolist(), "sign_kappa": {}}
    for r, upper in enumerate(UPPERS):
        for c, form in enumerate(FORMS):
            s = sign_map(upper, form)
            data["sign_kappa"][f"{upper}/{form}"] = s.astype(int).tolist()
            ax = axes[r, c]
            ax.pcolormesh(K1, LOG_ETA_PSI, s, cmap="coolwarm_r", vmin=-1, vmax=1, shading="nearest",
                          rasterized=True)
            _hold_panel(ax, K1, upper, "k--", 1, f"{_panel(axes, r, c)} upper {upper}, {form} formulation")
    return _write(out, "19", fig, data)


def _family(out: Path, number: str) -> FigureOutput:
    name, values = FAMILIES[number]
    base = {"pi_c": PI_C, "upsilon": UPSILON, "eta": ETA, "chi": CHI}
    fig, axes = _figure(
        2,
        2,
        f"Fig. {number}: κ over k1 for various {name} (χ={CHI:g}, η={ETA:g}, "
        f"Υ={UPSILON:g}, Πc={PI_C:g}, θm=π/4 unless varied); top axis λ1 for ℓ = 6 m",
    )
    data: dict[str, Any] = {
        "k1": K1.tolist(),
        "varied": name,
        "values": list(values),
        "base": base,
        "kappa": {},
    }
    for r, upper in enumerate(UPPERS):
        for c, form in enumerate(FORMS):
            ax = axes[r, c]
            for v in values:
                kap = kappa_no_rss(K1, **{**base, name: v}, upper=upper, formulation=form)
                data["kappa"][f"{upper}/{form}/{v:g}"] = kap.tolist()
                ax.plot(K1, kap, label=f"{name} = {v:g}")
            ax.axhline(0.0, color="black", lw=0.6)
            _labels(ax, f"{_panel(axes, r, c)} upper {upper}, {form} formulation", "k1", "κ = K ℓ",
                    legend=True)
            top = ax.secondary_xaxis(
                "top", functions=(lambda k: k * BHA_LENGTH_M, lambda m: m / BHA_LENGTH_M)
            )
            top.set_xlabel("λ1 (m)")
    return _write(out, number, fig, data)


def _tilt(out: Path, number: str, upper: str) -> FigureOutput:
    fig, axes = _figure(
        2,
        2,
        f"Fig. {number}: bit tilt ψ = −β over κ as k1 runs, upper {upper} "
        f"(χ={CHI:g}, η={ETA:g}, Πc={PI_C:g}, Υ={UPSILON:g}, θm=π/4 unless varied)",
    )
    data: dict[str, Any] = {"k1": K1.tolist(), "curves": {}}
    for r, (name, values) in enumerate((("pi_c", (10.0, 25.0, 50.0)), ("upsilon", (50.0, 100.0, 200.0)))):
        for c, form in enumerate(FORMS):
            ax = axes[r, c]
            for v in values:
                kw = {"pi_c": PI_C, "upsilon": UPSILON, name: v}
                kap = kappa_no_rss(K1, upper=upper, formulation=form, **kw)
                psi = -beta_no_rss(K1, upper=upper, formulation=form, **kw)
                data["curves"][f"{form}/{name}={v:g}"] = {"kappa": kap.tolist(), "psi": psi.tolist()}
                ax.plot(kap, psi, label=f"{name} = {v:g}")
            _labels(
                ax, f"{_panel(axes, r, c)} {form} formulation, varying {name}", "κ", "ψ = −β", legend=True,
                grid=True
            )
    return _write(out, number, fig, data)


def _regions(out: Path, number: str, upper: str) -> FigureOutput:
    fig, axes = _figure(
        1,
        2,
        f"Fig. {number}: regions I-IV (signs of C_Φ,κ, C_w,κ), upper {upper}, k2 = "
        f"{RSS_K2:g}; dashed C_Φ,κ = 0 (ηΨ = 6/k1²), dotted C_w,κ = 0 "
        f"(eq. {'(120)' if upper == 'blocked' else '(122)'})",
    )
    k1 = K1[K1 < 1.0 - 2 * RSS_K2 - 1e-3]
    data: dict[str, Any] = {
        "k1": k1.tolist(),
        "log10_eta_psi": LOG_ETA_PSI.tolist(),
        "k2": RSS_K2,
        "region": {},
    }
    for c, form in enumerate(FORMS):
        sp, sw = coefficient_signs(upper, form)
        region = np.where(sp > 0, np.where(sw > 0, 1, 2), np.where(sw < 0, 3, 4))
        region = np.where((sp == 0) | (sw == 0), 0, region)
        data["region"][form] = region.astype(int).tolist()
        ax = axes[0, c]
        _draw_regions(ax, k1, LOG_ETA_PSI, region)
        ax.plot(k1, np.log10(force_hold_eta_psi(k1)), "k--", lw=1)
        _hold_panel(ax, k1, upper, "k:", 1.5, f"{_panel(axes, 0, c)} {form} formulation")
    region_legend(fig)
    return _write(out, number, fig, data)


def _case_models() -> dict[str, Any]:
    cfg = load_config(CASE_STUDY_CONFIG)
    return {f: cfg.build_model(f, "blocked") for f in FORMULATIONS}


def fig31(out: Path) -> FigureOutput:
    from bha_advisor.model.tendency import GRID_SIZE as MAP_SIZE
    from bha_advisor.model.tendency import K1_RANGE as MAP_K1
    from bha_advisor.model.tendency import LOG_ETA_PSI_RANGE as MAP_LOG_ETA_PSI
    from bha_advisor.model.tendency import operating_point, tendency_regions

    fig, axes = _figure(
        1, 2, f"Fig. 31: drilling tendency of the case-study assembly, WOB {CASE_WOB_FIG34_T:g} t "
              f"({CASE_WOB_FIG34_T * N_PER_TONNE_FORCE / N_PER_KN:.1f} kN), upper blocked; "
              "circle: the operating point"
    )
    k1_axis = np.linspace(*MAP_K1, MAP_SIZE + 1)[1:]
    log_axis = np.linspace(MAP_LOG_ETA_PSI[1], MAP_LOG_ETA_PSI[0], MAP_SIZE)  # tendency_regions' rows
    data: dict[str, Any] = {"wob_t": CASE_WOB_FIG34_T, "k1": k1_axis.tolist(),
                            "log10_eta_psi": log_axis.tolist(), "operating_point": {}, "region": {}}
    models = _case_models()
    for c, form in enumerate(FORMS):
        m = models[form]
        p = m.predict(CASE_WOB_FIG34_T * N_PER_TONNE_FORCE, 0.0, CASE_THETA_M)
        region = tendency_regions(m)
        k1, eta_psi = operating_point(m, p.dimensionless.pi_c)
        data["operating_point"][form] = {"k1": k1, "eta_psi": eta_psi, "region": p.region}
        data["region"][form] = region.astype(int).tolist()
        ax = axes[0, c]
        _draw_regions(ax, k1_axis, log_axis, region)
        ax.plot(k1, math.log10(eta_psi), "wo", mec="k", ms=8)
        ax.set_ylim(*MAP_LOG_ETA_PSI)
        _labels(ax, f"{_panel(axes, 0, c)} {form} formulation: region {p.region} at k1 = {k1:.3f}, "
                    f"ηΨ = {eta_psi:.3g}", "k1", "log10 ηΨ")
    region_legend(fig)
    return _write(out, "31", fig, data)


def _dls_over_wob(model: Any, wob_t: Any, force_kn: float, theta_m: float) -> np.ndarray:
    """DLS (deg/100 ft) of ``model`` at each WOB of ``wob_t`` (t) with one RSS force (kN)."""
    return np.array(
        [
            model.predict(float(w) * N_PER_TONNE_FORCE, force_kn * N_PER_KN, theta_m).dls_deg_per_100ft
            for w in np.atleast_1d(wob_t)
        ]
    )


def _dls_panel(
    ax: Any, title: str, dls: Callable[[float], np.ndarray], data: dict[str, Any], key: str
) -> None:  # the abscissa: WOB in t, as the thesis's figures (the JSON keeps wob_t)
    """DLS over WOB for each force of CASE_FORCES_KN (``dls(force_kn)``); the curves go to ``data``."""
    for f in CASE_FORCES_KN:
        d = dls(f)
        data[f"{key}/{f:g}"] = d.tolist()
        ax.plot(CASE_WOB_T, d, label=f"F = {f:g} kN")
    _labels(ax, title, "WOB (t)", "DLS (deg/100 ft)", legend=True, grid=True)


def case_dls(form: str, wob_t: Any, force_kn: float, theta_m: float = CASE_THETA_M) -> np.ndarray:
    return _dls_over_wob(_case_models()[form], wob_t, force_kn, theta_m)


def fig32(out: Path) -> FigureOutput:
    fig, axes = _figure(
        1,
        2,
        "Fig. 32: DLS (deg/100 ft) of the case-study assembly over WOB, θm = π/8, "
        "λ1 = λ2 = 3.75 ft, upper blocked",
    )
    data: dict[str, Any] = {"wob_t": CASE_WOB_T.tolist(), "dls_deg_per_100ft": {}}
    for c, form in enumerate(FORMS):
        _dls_panel(axes[0, c], f"{_panel(axes, 0, c)} {form} formulation",
                   partial(case_dls, form, CASE_WOB_T),
                   data["dls_deg_per_100ft"], form)
    return _write(out, "32", fig, data)


def fig34(out: Path) -> FigureOutput:
    forces = np.linspace(-7.5, 7.5, 61)
    fig, axes = _figure(1, 2, "Fig. 34: influence of the RSS force, WOB 17.5 t, θm = π/8, upper blocked")
    data: dict[str, Any] = {"force_kn": forces.tolist(), "build_rate_deg_per_100ft": {}}
    for c, form in enumerate(FORMS):
        m = _case_models()[form]
        b = [
            m.predict(
                CASE_WOB_FIG34_T * N_PER_TONNE_FORCE, f * N_PER_KN, CASE_THETA_M
            ).build_rate_deg_per_100ft
            for f in forces
        ]
        data["build_rate_deg_per_100ft"][form] = b
        ax = axes[0, c]
        ax.plot(forces, b)
        ax.axhline(0.0, color="black", lw=0.6)
        _labels(ax, f"{_panel(axes, 0, c)} {form} formulation", "RSS force F (kN)", "build rate (deg/100 ft)",
                grid=True)
    return _write(out, "34", fig, data)


GAUGE_FACTORS = (0.5, 2.0)  # Fig. 33 (a) half and (b) double the bit gauge height


def gauge_dls(form: str, factor: float, wob_t: Any, force_kn: float) -> np.ndarray:
    """DLS (deg/100 ft) of the case-study assembly with its bit gauge height scaled by ``factor``."""
    from dataclasses import replace

    from bha_advisor.model.dimensional import StationaryModel

    m = _case_models()[form]
    scaled = StationaryModel(
        m.assembly,
        replace(m.bit, gauge_height_m=m.bit.gauge_height_m * factor),
        formulation=m.formulation,
        upper=m.upper,
    )
    return _dls_over_wob(scaled, wob_t, force_kn, CASE_THETA_M)


def fig33(out: Path) -> FigureOutput:
    fig, axes = _figure(
        2,
        2,
        "Fig. 33: DLS (deg/100 ft) with half (a, b) and double (c, d) the bit gauge height, "
        "θm = π/8, λ1 = λ2 = 3.75 ft, upper blocked",
    )
    data: dict[str, Any] = {
        "wob_t": CASE_WOB_T.tolist(),
        "gauge_factor": list(GAUGE_FACTORS),
        "dls_deg_per_100ft": {},
    }
    for r, factor in enumerate(GAUGE_FACTORS):
        for c, form in enumerate(FORMS):
            _dls_panel(axes[r, c], f"{_panel(axes, r, c)} gauge height x{factor:g}, {form} formulation",
                       partial(gauge_dls, form, factor, CASE_WOB_T),
                       data["dls_deg_per_100ft"], f"{form}/{factor:g}")
    return _write(out, "33", fig, data)


COEF_K2 = (0.05, 0.25)  # Fig. 27 (a) and (b)
COEF_ALPHA = (0.2, 0.8)  # Fig. 29 (a) and (b): alpha = chi / eta
COEF_LOG_ETA_PSI = np.linspace(-1.0, 4.0, 200)


def c_upsilon(k1: Any, eta_psi: Any, upper: str, eta: float = ETA, chi: float = CHI) -> np.ndarray:
    """C_Upsilon,kappa, the thesis's normalisation: (116)/(131) blocked, (G.2) free."""
    k1 = np.asarray(k1, dtype=float)
    psi = np.asarray(eta_psi, dtype=float) / eta
    if upper == "blocked":
        return np.asarray(
            24 * (2 * eta * psi**2 * chi * k1**2 + 3 * psi * (eta * k1 + 2 * chi * (k1 + 1)) + 6)
        )
    return np.asarray(
        8
        * (eta * psi**2 * chi * (4 - k1) * k1**2 + 3 * psi * (eta * (2 - k1) * k1 + 2 * chi * (k1 + 2)) + 18)
    )


def coefficient_maps(
    k2: float, formulation: str, upper: str = "blocked"
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(k1, C_Phi,kappa, C_w,kappa) over (COEF_LOG_ETA_PSI rows, k1 columns).

    C = (d kappa / d Phi or d sin theta_m) * Upsilon * C_Upsilon,kappa with C_Upsilon,kappa of
    (131) or (G.2): the thesis's own normalisation, exact for its formulation, applied
    unchanged to the consistent one (whose kappa has no printed decomposition).
    """
    k1, eta_psi, force, gravity = unit_responses(k2, COEF_LOG_ETA_PSI, upper, formulation)
    cu = c_upsilon(k1, eta_psi, upper) * UPSILON
    return k1[0], force * cu, gravity * cu


def _coef(out: Path, number: str, which: int, upper: str = "blocked") -> FigureOutput:
    label = ("C_Φ,κ", "C_w,κ")[which]
    fig, axes = _figure(
        2,
        2,
        f"Fig. {number}: {label} in (k1, ηΨ), upper {upper} (χ={CHI:g}, η={ETA:g}, "
        f"Υ={UPSILON:g}; C_Υ,κ of {'(131)' if upper == 'blocked' else '(G.2)'} as the normalisation)",
    )
    data: dict[str, Any] = {"log10_eta_psi": COEF_LOG_ETA_PSI.tolist(), "k2": list(COEF_K2), "maps": {}}
    for r, k2 in enumerate(COEF_K2):
        for c, form in enumerate(FORMS):
            k1, cp, cw = coefficient_maps(k2, form, upper)
            z = (cp, cw)[which]
            data["maps"][f"{form}/{k2:g}"] = {"k1": k1.tolist(), "c": z.tolist()}
            ax = axes[r, c]
            lim = float(np.nanpercentile(np.abs(z), 95))
            mesh = ax.pcolormesh(
                k1, COEF_LOG_ETA_PSI, z, cmap="RdBu_r", vmin=-lim, vmax=lim, shading="nearest",
                rasterized=True,
            )
            ax.contour(k1, COEF_LOG_ETA_PSI, z, levels=[0.0], colors="k", linewidths=1)
            fig.colorbar(mesh, ax=ax, label=label)
            _labels(ax, f"{_panel(axes, r, c)} k2 = {k2:g}, {form} formulation", "k1", "log10 ηΨ")
    return _write(out, number, fig, data)


def fig29(out: Path, number: str = "29", upper: str = "blocked") -> FigureOutput:
    fig, axes = _figure(
        1,
        2,
        f"Fig. {number}: C_Υ,κ of {'(131)' if upper == 'blocked' else '(G.2)'} in (k1, ηΨ), upper {upper}, "
        "for α = χ/η "
        f"(η = {ETA:g}); the same in both formulations by construction",
    )
    data: dict[str, Any] = {"k1": K1.tolist(), "log10_eta_psi": COEF_LOG_ETA_PSI.tolist(), "maps": {}}
    for c, alpha in enumerate(COEF_ALPHA):
        z = c_upsilon(K1[None, :], 10 ** COEF_LOG_ETA_PSI[:, None], upper, ETA, alpha * ETA)
        data["maps"][f"{alpha:g}"] = z.tolist()
        ax = axes[0, c]
        mesh = ax.pcolormesh(K1, COEF_LOG_ETA_PSI, np.log10(z), cmap="viridis", shading="nearest",
                             rasterized=True)
        fig.colorbar(mesh, ax=ax, label="log10 C_Υ,κ")
        _labels(ax, f"{_panel(axes, 0, c)} α = {alpha:g}", "k1", "log10 ηΨ")
    return _write(out, number, fig, data)


FIGURES: dict[str, Callable[[Path], FigureOutput]] = {
    "19": fig19,
    "20": lambda o: _family(o, "20"),
    "21": lambda o: _family(o, "21"),
    "22": lambda o: _family(o, "22"),
    "23": lambda o: _family(o, "23"),
    "24": lambda o: _tilt(o, "24", "blocked"),
    "25": lambda o: _regions(o, "25", "blocked"),
    "26": lambda o: _regions(o, "26", "free"),
    "27": lambda o: _coef(o, "27", 0),
    "28": lambda o: _coef(o, "28", 1),
    "29": fig29,
    "31": fig31,
    "32": fig32,
    "33": fig33,
    "34": fig34,
    "F.1": lambda o: _tilt(o, "F.1", "free"),
    "G.1": lambda o: _coef(o, "G.1", 0, "free"),
    "G.2": lambda o: _coef(o, "G.2", 1, "free"),
    "G.3": lambda o: fig29(o, "G.3", "free"),
}
# The figures of the list (Fig. 19-34 and appendices F, G) not reproduced, with the reason.
NOT_DONE: dict[str, str] = {
    "30": "not a parametric figure of the model: docs/model.md gives it no caption parameters to "
          "compute it from, so nothing is drawn rather than a guess",
}


def write_figures(out_dir: str | Path, only: list[str] | None = None) -> list[FigureOutput]:
    """Write the figures (all, or ``only``) into ``out_dir``; returns what was written.

    Raises:
        ValueError: an unknown figure number in ``only``.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    names = only or list(FIGURES)
    skipped = [n for n in names if n in NOT_DONE]
    if skipped:
        raise ValueError(f"figure {skipped[0]} is not reproduced: {NOT_DONE[skipped[0]]}")
    unknown = [n for n in names if n not in FIGURES]
    if unknown:
        raise ValueError(f"figure {', '.join(unknown)}: not reproduced (available: {', '.join(FIGURES)})")
    written = [FIGURES[n](out) for n in names]
    index = {"dpi": DPI, "formats": list(FORMATS),
             "figures": {f.number: {"svg": f.svg.name, "png": f.png.name, "data": f.data.name}
                         for f in written},
             "not_reproduced": {} if only else dict(NOT_DONE)}
    write_readable(out / INDEX_NAME, json.dumps(index, indent=2).encode())
    return written
