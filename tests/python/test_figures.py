"""The figure rules, checked from the SVGs the CLI writes (each panel is a
`<g class="panel" data-frame="x y w h" data-x="lo hi" data-y="lo hi">`): text at least 7 pt at a
3.5-inch column, equal aspect for spatial panels, separate metre and radian panels in Fig. 8,
10ⁿ labels and minor ticks on log axes, ticks on every axis (heat maps in metres, colour bar
in decades), nothing outside its frame, the Okabe–Ito palette, the Pareto front drawn; and the
PNG comparison itself can fail."""

import os
import re
import subprocess
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from conftest import compare_with_svg, read_png

HD2 = os.environ.get("HD2_BIN") or os.path.join(
    os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))), "target", "release", "hd2"
)
NS = "{http://www.w3.org/2000/svg}"
OKABE_ITO = {"#0072b2", "#e69f00", "#009e73", "#d55e00", "#cc79a7", "#56b4e9", "#000000", "#f0e442"}
POW10 = re.compile(r"^(\d×)?10[⁻]?[⁰¹²³⁴⁵⁶⁷⁸⁹]+$")


def run(*args):
    r = subprocess.run([HD2, *args], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    return r


@pytest.fixture(scope="module")
def figures(tmp_path_factory):
    out = tmp_path_factory.mktemp("figures")
    run("track", "--compare", "--quiet", "--out", str(out / "track"))
    run("workspace", "--resolution", "0.04", "--quiet", "--out", str(out / "workspace"))
    run("design", "--samples", "8", "--seed", "5", "--l2", "0.19:0.24", "--resolution", "0.06", "--quiet",
        "--out", str(out / "design"))
    return out


def svgs(figures):
    return sorted(figures.glob("*/*.svg"))


def panels(root):
    return [g for g in root.iter(f"{NS}g") if g.get("class") == "panel"]


def frame(g):
    return [float(v) for v in g.get("data-frame").split()]


def tick_labels(g, axis):
    return [t.text for grp in g.iter(f"{NS}g") if grp.get("class") == "ticks" and grp.get("data-axis") == axis
            for t in grp.iter(f"{NS}text")]


def test_text_is_at_least_7_pt_at_a_column_width(figures):
    for path in svgs(figures):
        root = ET.parse(path).getroot()
        width = float(root.get("width"))
        sizes = [float(t.get("font-size")) for t in root.iter(f"{NS}text")]
        assert sizes and min(sizes) * 3.5 * 72 / width >= 7.0, (path.name, min(sizes))


def test_every_axis_has_ticks_and_log_axes_decades_with_minors(figures):
    for path in svgs(figures):
        for g in panels(ET.parse(path).getroot()):
            for axis in ("x", "y"):
                assert len(tick_labels(g, axis)) >= 2, (path.name, axis)
            if g.get("data-log-y") == "true":
                labels = tick_labels(g, "y")
                assert all(POW10.match(s) for s in labels), labels
                minors = [grp for grp in g.iter(f"{NS}g") if grp.get("class") == "minor-ticks"]
                assert minors and len(list(minors[0])) >= 3, path.name


def test_fig8_has_separate_metre_and_radian_panels(figures):
    ps = panels(ET.parse(figures / "track" / "fig8_closure.svg").getroot())
    labels = [g.get("data-y-label") for g in ps]
    assert any("(m)" in s for s in labels) and any("(rad)" in s for s in labels)
    assert not any("(m)" in s and "rad" in s for s in labels)
    assert all(g.get("data-log-y") == "true" for g in ps)


def test_spatial_panels_have_equal_aspect(figures):
    checked = 0
    for path in (figures / "track" / "fig5_trajectory.svg", figures / "workspace" / "condition_slices.svg"):
        for g in panels(ET.parse(path).getroot()):
            assert g.get("data-equal-aspect") == "true", path.name
            x, y, w, h = frame(g)
            (xa, xb), (ya, yb) = ([float(v) for v in g.get(k).split()] for k in ("data-x", "data-y"))
            assert abs((xb - xa) / w - (yb - ya) / h) < 1e-9 * (xb - xa) / w, path.name
            checked += 1
    assert checked >= 3 + 1


def test_nothing_lies_outside_its_frame(figures):
    for path in svgs(figures):
        for g in panels(ET.parse(path).getroot()):
            x, y, w, h = frame(g)
            for c in g.iter(f"{NS}circle"):
                cx, cy, r = (float(c.get(k)) for k in ("cx", "cy", "r"))
                assert x + r <= cx <= x + w - r and y + r <= cy <= y + h - r, path.name
            for line in g.iter(f"{NS}polyline"):
                pts = np.array([[float(v) for v in p.split(",")] for p in line.get("points").split()])
                assert (pts[:, 0] >= x - 0.01).all() and (pts[:, 0] <= x + w + 0.01).all(), path.name
                assert (pts[:, 1] >= y - 0.01).all() and (pts[:, 1] <= y + h + 0.01).all(), path.name


def test_series_use_the_colour_blind_safe_palette(figures):
    for path in svgs(figures):
        if "slices" in path.name:
            continue  # heat maps: viridis
        root = ET.parse(path).getroot()
        colours = {e.get("stroke") for e in root.iter(f"{NS}polyline")} | {e.get("fill") for e in root.iter(f"{NS}circle")}
        assert colours and colours <= OKABE_ITO, (path.name, colours - OKABE_ITO)


def test_heat_maps_have_metre_ticks_and_a_decade_colour_bar(figures):
    root = ET.parse(figures / "workspace" / "condition_slices.svg").getroot()
    for g in panels(root):
        for axis, key in (("x", "data-x"), ("y", "data-y")):
            lo, hi = (float(v) for v in g.get(key).split())
            values = [float(s.replace("−", "-")) for s in tick_labels(g, axis)]
            assert len(values) >= 2 and all(lo <= v <= hi for v in values), (axis, values)
    bar = next(g for g in root.iter(f"{NS}g") if g.get("class") == "colorbar")
    labels = [t.text for grp in bar.iter(f"{NS}g") if grp.get("class") == "ticks" for t in grp.iter(f"{NS}text")]
    assert len(labels) >= 2 and all(POW10.match(s) for s in labels), labels


def test_design_tradeoff_draws_the_pareto_front(figures):
    root = ET.parse(figures / "design" / "tradeoff.svg").getroot()
    series = {g.get("data-name"): g for g in root.iter(f"{NS}g") if g.get("class") == "series"}
    front = next(g for name, g in series.items() if name.startswith("Pareto front"))
    line = front.find(f"{NS}polyline")
    n = int(re.search(r"\((\d+) designs?\)", next(k for k in series if k.startswith("Pareto"))).group(1))
    if n >= 2:
        xs = [float(p.split(",")[0]) for p in line.get("points").split()]
        assert len(xs) >= 2 and xs == sorted(xs)  # a line, left to right
    best = next(g for name, g in series.items() if name.startswith("best"))
    assert best.find(f"{NS}circle") is not None


def test_png_comparison_detects_a_missing_curve(figures):
    svg = figures / "track" / "fig5_trajectory.svg"
    px = read_png(svg.with_suffix(".png"))
    assert compare_with_svg(svg, px)[0] < 1e-3
    g = panels(ET.parse(svg).getroot())[0]
    x, y, w, h = (round(2 * v) for v in frame(g))
    damaged = px.copy()
    damaged[y + 4:y + h - 4, x + 4:x + w - 4] = 255  # the first panel's curves erased
    outside, _ = compare_with_svg(svg, damaged)
    assert outside > 1e-3
