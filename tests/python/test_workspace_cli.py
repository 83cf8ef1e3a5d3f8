"""`hd2 workspace` end to end: NPY and CSV tables agree, the point cloud decodes with its
fields, the summary has the volumes and class counts, heat maps are valid SVG, bad bounds fail."""

import json
import os
import struct
import subprocess
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from mcap_check import read_all

HD2 = os.environ.get("HD2_BIN") or os.path.join(
    os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))), "target", "release", "hd2"
)


def run(*args):
    return subprocess.run([HD2, *args], capture_output=True, text=True, timeout=600)


@pytest.fixture(scope="module")
def sweep(tmp_path_factory):
    out = tmp_path_factory.mktemp("ws")
    r = run("workspace", "--resolution", "0.04", "--quiet", "--out", str(out))
    assert r.returncode == 0, r.stderr
    return out


def test_tables_agree_and_summary(sweep):
    table = np.load(sweep / "workspace.npy")
    csv = np.genfromtxt(sweep / "workspace.csv", delimiter=",", names=True)
    assert table.shape == (729, 16)
    np.testing.assert_array_equal(table[:, 0], csv["x"])
    reachable = table[:, 6] == 1
    s = json.loads((sweep / "summary.json").read_text())
    assert s["reachable_poses"] == int(reachable.sum()) > 0
    assert abs(s["reachable_volume"] - reachable.sum() * 0.04**3) < 1e-12
    assert s["well_conditioned_volume"] <= s["reachable_volume"]
    assert sum(s["class_counts"].values()) == s["reachable_poses"]
    cond = table[reachable, 10]
    assert np.all(cond >= 1.0) and abs(np.median(cond) - s["median_condition"]) < 1e-9 * s["median_condition"]
    assert np.all(np.isnan(table[~reachable, 10]))


def test_point_cloud_decodes(sweep):
    msgs = read_all(sweep / "workspace.mcap")
    clouds = [(t, s, m) for t, s, m, _ in msgs if t == "/workspace"]
    assert len(clouds) == 1
    topic, schema, cloud = clouds[0]
    assert schema == "foxglove.PointCloud"
    names = [f.name for f in cloud.fields]
    assert names == ["x", "y", "z", "condition", "sigma_min", "class"]
    assert all(f.type == 8 for f in cloud.fields)  # FLOAT64
    data = cloud.data
    n = len(data) // cloud.point_stride
    table = np.load(sweep / "workspace.npy")
    assert n == int((table[:, 6] == 1).sum())
    x, y, z, cond = struct.unpack_from("<4d", data, 0)
    first = table[table[:, 6] == 1][0]
    assert (x, y, z, cond) == tuple(first[[0, 1, 2, 10]])
    # The device at home beside the cloud: its frames, its scene and its URDFs.
    topics = {t for t, *_ in msgs}
    assert {"/tf", "/scene", "/A/robot_description", "/B/robot_description"} <= topics


def test_heat_map_is_valid_svg(sweep):
    root = ET.parse(sweep / "condition_slices.svg").getroot()
    assert root.tag.endswith("svg") and len([e for e in root.iter() if e.tag.endswith("rect")]) > 100


def test_heat_map_png_shows_the_svg_cells(sweep, png_beside_svg):
    px = png_beside_svg(sweep / "condition_slices.svg")
    root = ET.parse(sweep / "condition_slices.svg").getroot()
    cells = [
        e for e in root.iter()
        if e.tag.endswith("rect") and e.get("fill", "none") not in ("none", "white") and e.get("x")
    ]
    assert len(cells) > 100
    # The centre pixel of every cell (heat-map cells and colour-bar steps) has the cell's colour.
    for e in cells:
        x, y, w, h = (float(e.get(k)) for k in ("x", "y", "width", "height"))
        r, g, b = px[int(2 * (y + h / 2)), int(2 * (x + w / 2))]
        assert f"#{r:02x}{g:02x}{b:02x}" == e.get("fill"), (e.attrib, (r, g, b))
    assert len({e.get("fill") for e in cells}) > 20


@pytest.mark.parametrize(
    "args, needle",
    [
        (["--bounds", "0,0,0,-1,1,1"], "x max"),
        (["--bounds", "0,0,0,1"], "expected 6"),
        (["--resolution", "0"], "resolution"),
        (["--resolution", "0.0001", "--bounds", "-1,-1,-1,1,1,1"], "--force"),
        (["--axis", "0,0,0"], "zero length"),
        (["--threshold", "0.5"], "--threshold"),
        # Issue 14: aborted allocating 1e11 axes (exit 134); refused from the size first.
        (["--tilt", "30", "--directions", "100000000000"], "reduce --directions"),
        (["--point", "0.2,-0.15,-0.05", "--tilt", "30", "--directions", "100000000000"], "reduce --directions"),
    ],
)
def test_bad_arguments(tmp_path, args, needle):
    r = run("workspace", "--quiet", "--out", str(tmp_path), *args)
    assert r.returncode != 0 and needle in r.stderr, (args, r.stderr)
    assert r.returncode in (1, 2) and "panicked" not in r.stderr and "backtrace" not in r.stderr


def test_orientation_workspace(tmp_path):
    r = run("workspace", "--point", "0.2,-0.15,-0.05", "--tilt", "60", "--directions", "12", "--quiet", "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    o = json.loads((tmp_path / "orientation.json").read_text())
    assert o["directions"] == 12 and len(o["tilts"]) == 12
    assert o["tilts"][0]["tilt_deg"] < 1e-6 and o["tilts"][0]["reachable"]
    assert abs(max(t["tilt_deg"] for t in o["tilts"]) - 60.0) < 1e-6
    table = np.load(tmp_path / "orientation.npy")
    assert table.shape == (12, 16) and int(table[:, 6].sum()) == o["reachable"]


def test_streamed_sweep_equals_the_python_table(tmp_path):
    """Issue 14: `hd2 workspace` streams its sweep a slab of grid lines (65 536 poses) at a
    time into the tables instead of holding every pose; over several slabs the tables, the
    summary and the cloud equal the whole sweep Python's `dev.workspace` returns."""
    import hd2

    out = tmp_path / "big"
    r = run("workspace", "--resolution", "0.01", "--tilt", "20", "--directions", "3", "--quiet", "--out", str(out))
    assert r.returncode == 0, r.stderr
    table = np.load(out / "workspace.npy")
    assert table.shape == (33**3 * 3, 16)  # 107 811 poses: two slabs
    dev = hd2.Device.hd2()
    lo = table[:, :3].min(axis=0)  # the default box: the home handle point ± 0.16 m
    axes = table[:3, 3:6]
    ws = dev.workspace(lo, lo + 0.32, 0.01, axes=list(axes))
    # The axes read back from the table are normalised again on the way in (an ulp apart), so
    # the tables agree to round-off rather than bit for bit (tests/workspace.rs checks that the
    # slabs are exactly the whole sweep); the same rows, reachability and classes exactly.
    assert ws.table.shape == table.shape
    np.testing.assert_array_equal(table[:, [0, 1, 2, 6, 15]], ws.table[:, [0, 1, 2, 6, 15]])
    np.testing.assert_allclose(table, ws.table, rtol=1e-9, atol=1e-12)
    csv = np.genfromtxt(out / "workspace.csv", delimiter=",", skip_header=1)
    np.testing.assert_array_equal(csv, table)
    s = json.loads((out / "summary.json").read_text())
    for k, v in ws.summary.items():
        if k in ("wall_time_s", "poses_per_second"):
            continue
        if isinstance(v, float):
            assert abs(s[k] - v) <= 1e-9 * abs(v), k
        else:
            assert s[k] == v, k
    (_, _, cloud, _), = [m for m in read_all(out / "workspace.mcap") if m[0] == "/workspace"]
    pts = np.frombuffer(cloud.data, dtype="<f8").reshape(-1, 6)
    np.testing.assert_array_equal(pts[:, [0, 1, 2, 3]], table[table[:, 6] == 1][:, [0, 1, 2, 10]])


def test_interrupted_sweep_leaves_no_tables(tmp_path):
    """Issue 14: SIGINT/SIGTERM stop the sweep between grid lines; the half-written tables are
    discarded (no file under its final name, no temporary), exit 130."""
    import signal
    import time

    p = subprocess.Popen(
        [HD2, "workspace", "--resolution", "0.004", "--quiet", "--out", str(tmp_path)],
        stderr=subprocess.PIPE,
        text=True,
    )
    time.sleep(1.5)
    p.send_signal(signal.SIGTERM)
    _, err = p.communicate(timeout=120)
    assert p.returncode == 130, err
    assert "interrupted" in err
    left = sorted(f.name for f in tmp_path.iterdir())
    assert left == [".hd2-run"], left


def test_dynamics_maps_are_pythons_table_with_a_cloud_and_heat_maps(tmp_path, png_beside_svg):
    """`hd2 workspace --measures apparent-mass,force` (issue 26): dynamics.npy is Python's
    `dev.dynamics_workspace` table on the same grid, dynamics.mcap a Foxglove point cloud of the
    measures at the reachable points, one heat map per measure, dynamics.json the summary."""
    import hd2

    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    device = os.path.join(root, "examples", "hd2_bodies.toml")
    bounds, res, limits = "0.08,-0.26,-0.14,0.32,-0.04,0.04", "0.04", "0.8,1,0.6,0.8,1,0.6"
    r = run("workspace", "--device", device, "--bounds", bounds, "--resolution", res, "--quiet",
            "--measures", "apparent-mass,force", "--torque-limits", limits, "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    table = np.load(tmp_path / "dynamics.npy")
    b = [float(x) for x in bounds.split(",")]
    dev = hd2.Device.from_toml(device)
    ours = dev.dynamics_workspace(b[:3], b[3:], float(res), torque_limits=[float(x) for x in limits.split(",")])
    assert np.array_equal(table, ours.table, equal_nan=True)
    reach = table[table[:, 6] == 1]
    assert len(reach) > 20 and np.isfinite(reach[:, 7:]).all()
    (_, schema, cloud, _), = [m for m in read_all(tmp_path / "dynamics.mcap") if m[0] == "/workspace"]
    assert schema == "foxglove.PointCloud"
    assert [f.name for f in cloud.fields] == ["x", "y", "z", "apparent_mass_min", "apparent_mass_max",
                                              "isotropic_force", "max_force"]
    assert cloud.point_stride == 56 and len(cloud.data) == 56 * len(reach)
    assert struct.unpack_from("<7d", cloud.data, 0) == tuple(reach[0][[0, 1, 2, 7, 8, 9, 10]])
    for stem in ("apparent_mass_slices", "force_capability_slices"):
        png_beside_svg(tmp_path / f"{stem}.svg")
    summary = json.loads((tmp_path / "dynamics.json").read_text())
    assert summary["reachable"] == len(reach)
    assert summary["isotropic_force_n"]["min"] == reach[:, 9].min()
