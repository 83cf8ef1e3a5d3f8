"""Shared checks for the tests: the PNG figures against their SVGs, read with Pillow and
rendered independently with CairoSVG (cairo + the system's DejaVu Sans; hd2 renders with resvg
and the DejaVu Sans the `dejavu` crate bundles); and the bodies the dynamics tests give the HD²."""

import io
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import cairosvg
import hd2
import numpy as np
import pytest
from PIL import Image


def read_png(path):
    """The pixels of a PNG as an (height, width, 3) uint8 array (opaque: alpha must be 255)."""
    with Image.open(path) as im:
        im.verify()
    with Image.open(path) as im:
        assert im.format == "PNG", path
        rgba = np.asarray(im.convert("RGBA"))
    assert (rgba[..., 3] == 255).all(), f"{path}: not opaque"
    return rgba[..., :3].copy()


def _render(svg_text, width, height):
    png = cairosvg.svg2png(bytestring=svg_text.encode(), output_width=width, output_height=height,
                           background_color="white")
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(np.int16)


def _dilate(mask, r):
    out = mask.copy()
    for axis in (0, 1):
        acc = out.copy()
        for s in range(1, r + 1):
            acc |= np.roll(out, s, axis=axis) | np.roll(out, -s, axis=axis)
        out = acc
    return out


def compare_with_svg(svg_path, px):
    """(fraction of non-text pixels that differ by more than 64 levels, ink ratio in the text
    areas) between the PNG pixels `px` and CairoSVG's rendering of the SVG at the PNG's size.
    Text is compared by its ink only: two renderers place glyphs a little differently."""
    text = svg_path.read_text(encoding="utf-8")
    h, w = px.shape[:2]
    full = _render(text, w, h)
    bare = _render(re.sub(r"<text\b[^>]*>.*?</text>", "", text, flags=re.S), w, h)
    text_mask = _dilate(np.abs(full - bare).max(axis=2) > 0, 12)
    png = px.astype(np.int16)
    outside = float((np.abs(png - full).max(axis=2)[~text_mask] > 64).mean())

    def ink(a):
        return float((255 - a[text_mask].mean(axis=1)).sum())

    return outside, ink(png) / max(ink(full), 1.0)


@pytest.fixture
def png_beside_svg():
    """Reads `name.png` beside `name.svg`, checks it is the SVG page at 2 px per unit, not blank,
    and the same figure as the SVG rendered by an independent renderer; returns its pixels."""

    def check(svg_path):
        root = ET.parse(svg_path).getroot()
        px = read_png(svg_path.with_suffix(".png"))
        size = (round(2 * float(root.get("height"))), round(2 * float(root.get("width"))))
        assert px.shape[:2] == size, (px.shape, size)
        assert (px != 255).any(axis=2).mean() > 0.01, "the PNG is (almost) blank"
        outside, ink = compare_with_svg(svg_path, px)
        assert outside < 1e-3, f"{svg_path.name}: {outside:.2%} of the graphics differ from the SVG"
        assert 0.9 < ink < 1.1, f"{svg_path.name}: text ink {ink:.2f}× the SVG's"
        return px

    return check


# Bodies for the dynamics tests (test_dynamics.py, test_simulate.py).

def random_body(rng):
    """(mass, com, inertia) of a turned box: a physical inertia."""
    m = 0.1 + rng.random()
    e = 0.01 + 0.1 * rng.random(3)
    d = m / 3 * np.array([e[1] ** 2 + e[2] ** 2, e[0] ** 2 + e[2] ** 2, e[0] ** 2 + e[1] ** 2])
    r, _ = np.linalg.qr(rng.standard_normal((3, 3)))
    return m, 0.1 * rng.standard_normal(3), r @ np.diag(d) @ r.T


def hd2_with_links(rng):
    """The HD2 device file with a physical body and a rotor on every joint of both arms (links
    given in the DH link frames, the device file's default)."""
    import tomllib

    spec = tomllib.loads((Path(__file__).resolve().parents[2] / "examples" / "hd2.toml").read_text())
    for arm in spec["arms"]:
        links = []
        for i in range(len(arm["joints"])):
            m, c, inertia = random_body(rng)
            links.append({
                "mass": m, "com": list(c),
                "inertia": {"ixx": inertia[0, 0], "iyy": inertia[1, 1], "izz": inertia[2, 2],
                            "ixy": inertia[0, 1], "ixz": inertia[0, 2], "iyz": inertia[1, 2]},
                "rotor_inertia": 1e-5 * (i + 1), "gear_ratio": 3.0,
            })
        arm["links"] = links
    return hd2.Device.from_dict(spec)
