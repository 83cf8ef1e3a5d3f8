"""Shared checks for the tests: an independent PNG reader (zlib and numpy), used to verify the
PNG plots the CLI writes beside its SVG ones."""

import struct
import xml.etree.ElementTree as ET
import zlib

import numpy as np
import pytest


def _unfilter(raw, width, height, bpp=3):
    """Undoes the PNG row filters; Sub and Up (the encoder's usual ones) vectorised."""
    stride = width * bpp
    out = np.zeros((height, stride), dtype=np.uint8)
    prev = np.zeros(stride, dtype=np.int64)
    for y in range(height):
        i = y * (stride + 1)
        ftype = raw[i]
        line = np.frombuffer(raw, dtype=np.uint8, count=stride, offset=i + 1).astype(np.int64)
        if ftype == 1:
            line = np.cumsum(line.reshape(width, bpp), axis=0).reshape(-1) % 256
        elif ftype == 2:
            line = (line + prev) % 256
        elif ftype in (3, 4):
            line = line.copy()
            for x in range(stride):
                a = int(line[x - bpp]) if x >= bpp else 0
                b = int(prev[x])
                c = int(prev[x - bpp]) if x >= bpp else 0
                if ftype == 3:
                    pred = (a + b) // 2
                else:
                    p = a + b - c
                    pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                    pred = a if pa <= pb and pa <= pc else (b if pb <= pc else c)
                line[x] = (line[x] + pred) % 256
        elif ftype != 0:
            raise ValueError(f"bad PNG filter {ftype}")
        out[y] = line
        prev = line
    return out.reshape(height, width, bpp)


def read_png(path):
    """The pixels, an (height, width, 3) uint8 array, of an 8-bit RGB PNG; checks signature and CRCs."""
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", f"{path}: not a PNG"
    i, idat, header, chunks = 8, b"", None, []
    while i < len(data):
        (n,) = struct.unpack(">I", data[i : i + 4])
        kind, body = data[i + 4 : i + 8], data[i + 8 : i + 8 + n]
        (crc,) = struct.unpack(">I", data[i + 8 + n : i + 12 + n])
        assert zlib.crc32(kind + body) == crc, f"{path}: bad CRC in {kind}"
        chunks.append(kind)
        if kind == b"IHDR":
            header = struct.unpack(">IIBBBBB", body)
        elif kind == b"IDAT":
            idat += body
        i += 12 + n
    assert chunks[0] == b"IHDR" and chunks[-1] == b"IEND", chunks
    width, height, depth, color, _, _, interlace = header
    assert (depth, color, interlace) == (8, 2, 0), "8-bit RGB, not interlaced"
    return _unfilter(zlib.decompress(idat), width, height)


@pytest.fixture
def png_beside_svg():
    """Reads `name.png` beside `name.svg`, checks it is the SVG page at 2 px per unit and not
    blank, and returns its pixels ((height, width, 3) uint8)."""

    def check(svg_path):
        root = ET.parse(svg_path).getroot()
        px = read_png(svg_path.with_suffix(".png"))
        size = (round(2 * float(root.get("height"))), round(2 * float(root.get("width"))))
        assert px.shape[:2] == size, (px.shape, size)
        assert (px != 255).any(axis=2).mean() > 0.01, "the PNG is (almost) blank"
        return px

    return check
