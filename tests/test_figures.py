"""The reproduced thesis figures: their numbers against the thesis's closed forms and tables."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from bha_advisor.cli import main
from bha_advisor.view import figures as fg

UPPER_POLES = {"blocked": (1.0 / 3.0,), "free": ((3.0 - math.sqrt(5.0)) / 2.0,)}  # where (80)/(82) diverge


FIGS: dict[str, Any] = {}  # number -> the matplotlib Figure written (kept by the fixture)


@pytest.fixture(scope="module")
def out(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("figs")
    real = fg._write

    def keep(o: Path, number: str, fig: Any, data: dict[str, Any]) -> fg.FigureOutput:
        FIGS[number] = fig
        return real(o, number, fig, data)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(fg, "_write", keep)
        written = fg.write_figures(d)
    assert [f.number for f in written] == list(fg.FIGURES) and "33" in fg.FIGURES
    for f in written:
        assert f.png.stat().st_size > 20_000 and f.data.stat().st_size > 100
    return d


# -- paper-ready: formats, resolution, titles that fit, panel letters, one region legend ------------

THE_LIST = [str(n) for n in range(19, 35)] + ["F.1", "G.1", "G.2", "G.3"]  # the thesis's figures


def test_every_figure_of_the_list_is_written_or_has_a_reason(out: Path) -> None:
    index = json.loads((out / fg.INDEX_NAME).read_text())
    assert not set(index["figures"]) & set(index["not_reproduced"])
    assert set(index["figures"]) | set(index["not_reproduced"]) == set(THE_LIST)
    assert index["not_reproduced"]["30"] and index["dpi"] == fg.DPI == 200
    for number, files in index["figures"].items():
        for kind in ("svg", "png", "data"):
            assert (out / files[kind]).is_file(), (number, kind)


def test_pngs_are_200_dpi_and_svgs_are_vector(out: Path) -> None:
    import xml.etree.ElementTree as ET

    from PIL import Image

    for number in fg.FIGURES:
        fig = FIGS[number]
        with Image.open(out / f"fig_{number}.png") as im:
            assert im.info["dpi"] == pytest.approx((fg.DPI, fg.DPI), abs=0.01), number
            w_in, h_in = fig.get_size_inches()
            assert im.size == (round(w_in * fg.DPI), round(h_in * fg.DPI)), number
        svg = out / f"fig_{number}.svg"
        assert ET.parse(svg).getroot().tag == "{http://www.w3.org/2000/svg}svg", number
        assert svg.stat().st_size < 5_000_000, number  # the maps rasterized inside, the rest vector


def test_everything_drawn_fits_inside_its_figure(out: Path) -> None:
    """The bounding box of every artist drawn (titles, labels, legends, colour bars: what
    ``bbox_inches='tight'`` would crop to) lies inside the page: nothing is clipped."""
    tol_in = 0.01
    for number, fig in FIGS.items():
        fig.draw_without_rendering()  # the layout of a draw, without rasterizing the maps again
        renderer = fig.canvas.get_renderer()
        w_in, h_in = fig.get_size_inches()
        tight = fig.get_tightbbox(renderer)  # inches
        assert tight.x0 >= -tol_in and tight.y0 >= -tol_in, (number, tight)
        assert tight.x1 <= w_in + tol_in and tight.y1 <= h_in + tol_in, (number, tight)
        (title,) = [t for t in fig.texts if t.get_text() == fig.get_suptitle()]
        e = title.get_window_extent(renderer)
        assert 0.0 <= e.x0 and e.x1 <= fig.bbox.x1 and e.y1 <= fig.bbox.y1, (number, title.get_text())
        assert fig.get_suptitle().startswith(f"Fig. {number}:"), number


def test_panel_letters_run_in_reading_order(out: Path) -> None:
    import re

    for number, fig in FIGS.items():
        titles = [ax.get_title() for ax in fig.axes if ax.get_title()]
        letters = [m.group(1) for t in titles if (m := re.match(r"^\(([a-z])\) ", t))]
        assert letters == [chr(ord("a") + i) for i in range(len(titles))], (number, titles)


def test_regions_have_one_colour_table_and_one_legend(out: Path) -> None:
    from matplotlib.collections import QuadMesh

    from bha_advisor.model.tendency import REGION_NAMES
    from bha_advisor.view.tendency_image import REGION_COLORS

    want = [tuple(np.round(c / 255.0, 6)) for c in REGION_COLORS]
    for number in ("25", "26", "31"):
        fig = FIGS[number]
        assert len(fig.legends) == 1 and not any(ax.get_legend() for ax in fig.axes), number
        legend = fig.legends[0]
        assert [t.get_text() for t in legend.get_texts()] == list(REGION_NAMES), number
        got = [tuple(np.round(h.get_facecolor()[:3], 6)) for h in legend.legend_handles]
        assert got == want, number
        for ax in fig.axes:
            for mesh in (m for m in ax.collections if isinstance(m, QuadMesh)):
                colours = [tuple(np.round(mesh.cmap(mesh.norm(r))[:3], 6)) for r in range(5)]
                assert colours == want, number


def test_fig30_is_refused_with_its_reason(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="30 is not reproduced: not a parametric figure"):
        fg.write_figures(tmp_path, ["30"])


def load(out: Path, number: str) -> dict[str, object]:
    return dict(json.loads((out / f"fig_{number}.json").read_text()))


def closed_form_roots(k1: np.ndarray, eta_psi: float, upper: str) -> list[float]:
    """k1 where the holding line (80)/(82) equals eta_psi, inside the grid (poles excluded)."""
    fine = np.linspace(k1[0], k1[-1], 200_001)
    with np.errstate(all="ignore"):
        g = fg.hold_eta_psi(fine, upper) - eta_psi
    s = np.sign(g)
    idx = np.flatnonzero(s[:-1] * s[1:] < 0)
    return [float(fine[i]) for i in idx if not any(fine[i] <= p <= fine[i + 1] for p in UPPER_POLES[upper])]


def sign_changes(k1: np.ndarray, values: np.ndarray) -> list[float]:
    s = np.sign(values)
    idx = np.flatnonzero(s[:-1] * s[1:] < 0)
    return [float(0.5 * (k1[i] + k1[i + 1])) for i in idx]


STEP = float(fg.K1[1] - fg.K1[0])


def test_fig19_boundaries_follow_80_and_82(out: Path) -> None:
    d = load(out, "19")
    k1 = np.array(d["k1"])
    checked = 0
    for key, sign in d["sign_kappa"].items():  # type: ignore[attr-defined]
        upper = key.split("/")[0]
        s = np.array(sign)
        for row in range(0, len(fg.LOG_ETA_PSI), 15):
            eta_psi = 10 ** fg.LOG_ETA_PSI[row]
            got, want = sign_changes(k1, s[row]), closed_form_roots(k1, eta_psi, upper)
            assert len(got) == len(want), (key, eta_psi, got, want)
            assert got == pytest.approx(want, abs=STEP), (key, eta_psi)
            checked += len(want)
    assert checked > 40
    # the always-dropping windows (81) and (83): every eta Psi drops there
    for key, sign in d["sign_kappa"].items():  # type: ignore[attr-defined]
        lo, hi = (
            (2 ** (1 / 3) - 1, 1 / 3)
            if key.startswith("blocked")
            else ((math.sqrt(13) - 3) / 2, (3 - math.sqrt(5)) / 2)
        )
        cols = (k1 > lo + STEP) & (k1 < hi - STEP)
        assert (np.array(sign)[:, cols] < 0).all(), key


@pytest.mark.parametrize("number", ["20", "21", "22", "23"])
def test_fig20_to_23_zero_crossings_are_where_the_closed_forms_put_them(out: Path, number: str) -> None:
    d = load(out, number)
    k1 = np.array(d["k1"])
    name = str(d["varied"])
    n = 0
    for key, kappa in d["kappa"].items():  # type: ignore[attr-defined]
        upper, _, value = key.split("/")
        p = {**d["base"], name: float(value)}  # type: ignore[dict-item]
        eta_psi = p["eta"] * p["pi_c"] / p["upsilon"]
        got, want = sign_changes(k1, np.array(kappa)), closed_form_roots(k1, eta_psi, upper)
        assert got == pytest.approx(want, abs=STEP), (key, got, want)
        n += len(want)
    assert n >= 20


def test_fig20_small_k1_limit_is_86_and_88() -> None:
    k1 = np.array([1e-4])
    psi = fg.PI_C / fg.UPSILON
    s = math.sin(fg.THETA_M)
    blocked = fg.kappa_no_rss(k1, upper="blocked", formulation="thesis")[0]
    free = fg.kappa_no_rss(k1, upper="free", formulation="thesis")[0]
    assert blocked == pytest.approx(s / (12 * fg.UPSILON * (fg.CHI * psi + 1)), rel=2e-3)
    assert free == pytest.approx(s / (4 * fg.UPSILON * (2 * fg.CHI * psi + 3)), rel=2e-3)


@pytest.mark.parametrize(("number", "upper"), [("25", "blocked"), ("26", "free")])
def test_fig25_26_region_boundaries_follow_119_to_122(out: Path, number: str, upper: str) -> None:
    d = load(out, number)
    k1 = np.array(d["k1"])
    logs = np.array(d["log10_eta_psi"])
    dlog = float(logs[1] - logs[0])
    for form, region in d["region"].items():  # type: ignore[attr-defined]
        r = np.array(region)
        c_phi_pos = (r == 1) | (r == 2)
        c_w_pos = (r == 1) | (r == 4)
        for col in range(0, len(k1), 20):
            want = math.log10(6.0 / k1[col] ** 2)  # C_Phi,kappa = 0 ((119) corrected = (121))
            flips = [
                0.5 * (logs[i] + logs[i + 1]) for i in np.flatnonzero(np.diff(c_phi_pos[:, col].astype(int)))
            ]
            if logs[0] < want < logs[-1]:
                assert flips == pytest.approx([want], abs=dlog), (form, k1[col])
            else:
                assert flips == [], (form, k1[col])
        for row in range(0, len(logs), 25):
            got = sign_changes(k1, np.where(c_w_pos[row], 1.0, -1.0))
            assert got == pytest.approx(closed_form_roots(k1, 10 ** logs[row], upper), abs=STEP), (form, row)


def test_fig32_dls_equal_the_case_study_table(
    out: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    table = tmp_path / "case.json"
    assert main(["case-study", "--out", str(table)]) == 0
    capsys.readouterr()
    cs = json.loads(table.read_text())
    d = load(out, "32")
    wob = np.array(d["wob_t"])
    checked = 0
    for form, rows in cs["tables"].items():
        for row in rows:
            i = int(np.argmin(np.abs(wob - row["wob_t"])))
            assert wob[i] == pytest.approx(row["wob_t"])
            for f, want in zip(cs["force_kn"], row["dls_deg_per_100ft"], strict=True):
                got = d["dls_deg_per_100ft"][f"{form}/{f:g}"][i]  # type: ignore[index]
                assert got == pytest.approx(want, rel=1e-12), (form, row["wob_t"], f)
                checked += 1
    assert checked == 2 * 4 * 4


def test_fig34_is_affine_in_the_force(out: Path) -> None:
    d = load(out, "34")
    f = np.array(d["force_kn"])
    for form, b in d["build_rate_deg_per_100ft"].items():  # type: ignore[attr-defined]
        fit = np.polyfit(f, b, 1)
        assert np.abs(np.polyval(fit, f) - b).max() < 1e-9 * max(1.0, np.abs(b).max()), form  # §3


def test_cli_figures_says_where_and_refuses_unknown_numbers(tmp_path: Path) -> None:
    cli = [sys.executable, "-m", "bha_advisor.cli", "figures", "--out", str(tmp_path)]
    ok = subprocess.run(
        [*cli, "--only", "32", "34"], capture_output=True, text=True, timeout=300, check=False
    )
    assert ok.returncode == 0, ok.stderr
    assert f"wrote {tmp_path / 'fig_32.png'}" in ok.stdout and (tmp_path / "fig_34.json").is_file()
    bad = subprocess.run([*cli, "--only", "99"], capture_output=True, text=True, timeout=300, check=False)
    assert bad.returncode == 2 and "Traceback" not in bad.stderr and "figure 99" in bad.stderr


def test_fig33_half_gauge_steers_more_double_gauge_less(out: Path) -> None:
    d33, d32 = load(out, "33"), load(out, "32")
    for form in fg.FORMS:
        for f in fg.CASE_FORCES_KN:
            half = np.array(d33["dls_deg_per_100ft"][f"{form}/0.5/{f:g}"])  # type: ignore[index]
            double = np.array(d33["dls_deg_per_100ft"][f"{form}/2/{f:g}"])  # type: ignore[index]
            nominal = np.array(d32["dls_deg_per_100ft"][f"{form}/{f:g}"])  # type: ignore[index]
            assert (half > nominal).all() and (nominal > double).all(), (form, f)  # thesis Part IV §3


def test_fig27_is_the_corrected_116_and_fig28_changes_sign_on_120(out: Path) -> None:
    d27, d28 = load(out, "27"), load(out, "28")
    eta_psi = 10 ** np.array(d27["log10_eta_psi"])[:, None]
    for k2 in fg.COEF_K2:
        m = d27["maps"][f"thesis/{k2:g}"]  # type: ignore[index]
        k1 = np.array(m["k1"])[None, :]
        want = 3 * (1 - k1 - 2 * k2) ** 2 * (6 - eta_psi * k1**2)  # (116) corrected, docs/model.md §4
        assert np.array(m["c"]) == pytest.approx(want, rel=1e-8, abs=1e-9)
        for form in fg.FORMS:
            w = d28["maps"][f"{form}/{k2:g}"]  # type: ignore[index]
            kk, c = np.array(w["k1"]), np.array(w["c"])
            for row in range(0, len(eta_psi), 40):
                got = sign_changes(kk, c[row])
                assert got == pytest.approx(
                    closed_form_roots(kk, float(eta_psi[row, 0]), "blocked"), abs=STEP
                )
    assert set(load(out, "29")["maps"]) == {"0.2", "0.8"}  # type: ignore[arg-type]


def test_g1_g2_are_the_closed_forms_of_appendix_g(out: Path) -> None:
    g1, g2 = load(out, "G.1"), load(out, "G.2")
    eta_psi = 10 ** np.array(g1["log10_eta_psi"])[:, None]
    for k2 in fg.COEF_K2:
        m1, m2 = g1["maps"][f"thesis/{k2:g}"], g2["maps"][f"thesis/{k2:g}"]  # type: ignore[index]
        k1 = np.array(m1["k1"])[None, :]
        c_phi = 3 * (1 - k1 - 2 * k2) ** 2 * (6 - eta_psi * k1**2)  # (G.2)
        c_w = -2 * (eta_psi * (k1**2 - 3 * k1 + 1) * k1**2 + 6 * (k1**2 + 3 * k1 - 1))  # (G.2)
        assert np.array(m1["c"]) == pytest.approx(c_phi, rel=1e-8, abs=1e-9)
        assert np.array(m2["c"]) == pytest.approx(c_w, rel=1e-8, abs=1e-9)
    assert set(load(out, "G.3")["maps"]) == {"0.2", "0.8"}  # type: ignore[arg-type]
