"""`hd2 track` end to end: the MCAP log read back with the `mcap` package (topics, schema names,
every message decodes, counts match the steps, timestamps increase), the SVG figures, the
summary, --compare, and SIGINT leaving a readable file. Uses the CLI that scripts/test builds
(HD2_BIN)."""

import json
import os
import signal
import subprocess
import time
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.records import Channel, Message
from mcap.stream_reader import StreamReader

HD2 = os.environ.get("HD2_BIN") or os.path.join(
    os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))), "target", "release", "hd2"
)

EXPECTED = {
    "/tf": "foxglove.FrameTransforms",
    "/handle/desired": "foxglove.PoseInFrame",
    "/handle/actual": "foxglove.PoseInFrame",
    "/joints": "hd2.JointStates",
    "/metrics": "hd2.TrackMetrics",
    "/log": "foxglove.Log",
}


def run(*args, **kw):
    assert os.path.exists(HD2), f"build the CLI first (cargo build --release -p hd2-cli): {HD2}"
    return subprocess.run([HD2, *args], capture_output=True, text=True, timeout=600, **kw)


@pytest.fixture(scope="module")
def compare_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("track")
    r = run("track", "--compare", "--quiet", "--out", str(out))
    assert r.returncode == 0, r.stderr
    return out


def read_mcap(path, allow_truncated=False):
    counts, last_time, schemas, attachments, metadata = {}, {}, {}, [], {}
    if allow_truncated:
        return read_truncated(path)
    with open(path, "rb") as f:
        reader = make_reader(f)
        try:
            for schema, channel, message in reader.iter_messages():
                schemas[channel.topic] = (schema.name, schema.encoding, channel.message_encoding)
                json.loads(schema.data)  # the JSON schema parses
                decoded = json.loads(message.data)  # every message decodes
                assert isinstance(decoded, dict)
                assert message.log_time >= last_time.get(channel.topic, -1)
                if channel.topic != "/log":
                    assert message.log_time > last_time.get(channel.topic, -1), "timestamps increase"
                last_time[channel.topic] = message.log_time
                counts[channel.topic] = counts.get(channel.topic, 0) + 1
            if not allow_truncated:
                f.seek(0)
                reader = make_reader(f)
                attachments = [a.name for a in reader.iter_attachments()]
                metadata = {m.name: m.metadata for m in reader.iter_metadata()}
        except Exception:
            if not allow_truncated:
                raise
    return counts, schemas, attachments, metadata


def read_truncated(path):
    """A killed run's file has no footer and an unfinished last chunk: read it as a stream of
    records up to where it stops; every message before that must decode."""
    counts, topics = {}, {}
    with open(path, "rb") as f:
        try:
            for rec in StreamReader(f).records:
                if isinstance(rec, Channel):
                    topics[rec.id] = rec.topic
                elif isinstance(rec, Message):
                    assert isinstance(json.loads(rec.data), dict)
                    counts[topics[rec.channel_id]] = counts.get(topics[rec.channel_id], 0) + 1
        except Exception:
            pass  # the unfinished tail
    return counts, {}, [], {}


def test_mcap_topics_schemas_and_counts(compare_run):
    counts, schemas, attachments, metadata = read_mcap(compare_run / "track.mcap")
    steps = 6283
    for topic, name in EXPECTED.items():
        if topic == "/log":
            continue  # no warnings on the default run
        assert schemas[topic][0] == name, topic
        assert schemas[topic][1] == "jsonschema" and schemas[topic][2] == "json"
        assert counts[topic] == steps + 1, (topic, counts[topic])  # the start pose, then every step
    assert sorted(attachments) == ["A.urdf", "B.urdf"]
    assert metadata["device"]["name"] == "HD2 reference"
    assert metadata["track"]["controller"] == "admissible"


def test_tf_has_every_frame_and_metrics_are_plottable(compare_run):
    with open(compare_run / "track.mcap", "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages(topics=["/tf", "/metrics", "/joints"]):
            m = json.loads(message.data)
            if channel.topic == "/tf":
                children = {t["child_frame_id"] for t in m["transforms"]}
                for arm in "AB":
                    assert {f"{arm}/base", f"{arm}/tip"} | {f"{arm}/q{i}" for i in range(1, 7)} <= children
                assert "handle" in children
                q = m["transforms"][0]["rotation"]
                assert abs(q["x"] ** 2 + q["y"] ** 2 + q["z"] ** 2 + q["w"] ** 2 - 1) < 1e-12
            elif channel.topic == "/metrics":
                for key in ("tracking_error", "closure_error_midpoint", "closure_error_axis_angle",
                            "closure_error_attachment", "sigma_min", "condition"):
                    assert isinstance(m[key], float), key
            else:
                assert len(m["names"]) == len(m["positions"]) == 12
            break


def test_summary_and_compare(compare_run):
    s = json.loads((compare_run / "summary.json").read_text())
    assert set(s) == {"admissible", "paper"}
    a, p = s["admissible"], s["paper"]
    for run_ in (a, p):
        assert {"max_tracking_error", "final_tracking_error", "min_condition", "wall_time_s", "steps_per_second"} <= set(run_)
        closure = [k for k in run_ if "closure_error" in k]
        assert sorted(closure) == ["max_closure_error_attachment", "max_closure_error_axis_angle", "max_closure_error_midpoint"]
    assert a["max_closure_error_midpoint"] <= 1e-12 and not a["loop_opened"]
    assert p["loop_opened"] and "loop opened" in p["verdict"]
    assert p["max_closure_error_midpoint"] > 0.01
    counts, *_ = read_mcap(compare_run / "track_paper.mcap")
    assert counts["/metrics"] == 6284


def test_svg_figures_are_valid(compare_run):
    for name in ("fig5_trajectory.svg", "fig6_joints.svg", "fig8_closure.svg", "tracking_error.svg"):
        root = ET.parse(compare_run / name).getroot()
        assert root.tag.endswith("svg")
        lines = [e for e in root.iter() if e.tag.endswith("polyline")]
        assert lines and all(len(e.get("points").split()) > 10 for e in lines), name
    # With --compare, both controllers share the closure plot.
    text = (compare_run / "fig8_closure.svg").read_text()
    assert "admissible" in text and "paper" in text


def test_png_figures_beside_the_svg_ones(compare_run, png_beside_svg):
    for name in ("fig5_trajectory.svg", "fig6_joints.svg", "fig8_closure.svg", "tracking_error.svg"):
        px = png_beside_svg(compare_run / name)
        # Every series colour of the SVG's polylines is painted somewhere in the PNG.
        root = ET.parse(compare_run / name).getroot()
        strokes = {e.get("stroke") for e in root.iter() if e.tag.endswith("polyline")}
        painted = {f"#{r:02x}{g:02x}{b:02x}" for r, g, b in np.unique(px.reshape(-1, 3), axis=0)}
        assert strokes and strokes <= painted, (name, strokes - painted)


def test_sigint_finishes_the_file(tmp_path):
    p = subprocess.Popen([HD2, "track", "--trajectory", "hold", "--duration", "3600", "--quiet", "--out", str(tmp_path)],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(1.5)
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 130, err
    assert "interrupted" in err
    counts, schemas, attachments, metadata = read_mcap(tmp_path / "track.mcap")  # complete: summary and footer
    assert counts["/metrics"] > 100 and counts["/log"] >= 1
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["admissible"]["interrupted"] is True


def test_killed_run_stays_readable_up_to_the_last_chunk(tmp_path):
    p = subprocess.Popen([HD2, "track", "--trajectory", "hold", "--duration", "3600", "--quiet", "--out", str(tmp_path)],
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    time.sleep(1.5)
    p.kill()
    p.wait(timeout=30)
    counts, *_ = read_mcap(tmp_path / "track.mcap", allow_truncated=True)
    assert counts.get("/metrics", 0) >= 250  # at least one flushed chunk (every 250 steps)


def test_bad_flags_fail_fast(tmp_path):
    for args, needle in [
        (["--dt", "0"], "--dt"),
        (["--gain", "-1"], "--gain"),
        (["--controller", "pid"], "invalid value"),
        (["--trajectory", str(tmp_path / "missing.csv")], "cannot read"),
        (["--trajectory", "hold", "--duration", "-1"], "--duration"),
    ]:
        r = run("track", "--quiet", "--out", str(tmp_path), *args)
        assert r.returncode != 0 and needle in r.stderr, (args, r.stderr)


def test_csv_trajectory(tmp_path):
    csv = tmp_path / "path.csv"
    csv.write_text("t,x,y,z\n0,0.20,-0.15,-0.05\n0.5,0.21,-0.15,-0.05\n1.0,0.21,-0.14,-0.05\n")
    r = run("track", "--trajectory", str(csv), "--quiet", "--out", str(tmp_path / "o"))
    assert r.returncode == 0, r.stderr
    s = json.loads((tmp_path / "o" / "summary.json").read_text())["admissible"]
    assert s["steps"] == 1000 and s["max_closure_error_midpoint"] < 1e-12
