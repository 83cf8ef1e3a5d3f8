"""`hd2 track` end to end: the MCAP log read back with the `mcap` package (topics, schema names,
every message decodes, counts match the steps, timestamps increase), the SVG figures, the
summary, --compare, and SIGINT leaving a readable file. Uses the CLI that scripts/test builds
(HD2_BIN)."""

import json
import os
import shutil
import signal
import subprocess
import time
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader
from mcap_check import JsonDecoders, ProtobufDecoders, check_json_message, check_json_schema, read_all

HD2 = os.environ.get("HD2_BIN") or os.path.join(
    os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))), "target", "release", "hd2"
)

EXPECTED = {
    "/tf": "foxglove.FrameTransforms",
    "/scene": "foxglove.SceneUpdate",
    "/handle/trail": "foxglove.SceneUpdate",
    "/handle/desired": "foxglove.PoseInFrame",
    "/handle/actual": "foxglove.PoseInFrame",
    "/joints": "foxglove.JointStates",
    "/metrics": "hd2.TrackMetrics",
    "/log": "foxglove.Log",
    "/A/robot_description": "std_msgs/String",
    "/B/robot_description": "std_msgs/String",
}
PER_STEP = ("/tf", "/handle/desired", "/handle/actual", "/joints", "/metrics")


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
    """Counts per topic, schema names, attachments and metadata; every message decoded (and
    every schema checked) by mcap_check.read_all."""
    if allow_truncated:
        return read_truncated(path)
    counts, last_time, schemas = {}, {}, {}
    for topic, schema, decoded, log_time in read_all(path):
        schemas[topic] = schema
        assert decoded is not None
        assert log_time >= last_time.get(topic, -1)
        if topic in PER_STEP:
            assert log_time > last_time.get(topic, -1), "timestamps increase"
        last_time[topic] = log_time
        counts[topic] = counts.get(topic, 0) + 1
    with open(path, "rb") as f:
        reader = make_reader(f)
        attachments = [a.name for a in reader.iter_attachments()]
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
    return counts, schemas, attachments, metadata


def read_truncated(path):
    """A killed run's file has no footer and an unfinished last chunk: read it as a stream of
    records up to where it stops; every message before that must decode."""
    counts, channels, schemas = {}, {}, {}
    factories = [ProtobufDecoders(), JsonDecoders()]
    with open(path, "rb") as f:
        try:
            for rec in StreamReader(f).records:
                if isinstance(rec, Schema):
                    schemas[rec.id] = rec
                elif isinstance(rec, Channel):
                    channels[rec.id] = rec
                elif isinstance(rec, Message):
                    ch = channels[rec.channel_id]
                    decode = next(d for d in (fa.decoder_for(ch.message_encoding, schemas[ch.schema_id]) for fa in factories) if d)
                    assert decode(rec.data) is not None
                    counts[ch.topic] = counts.get(ch.topic, 0) + 1
        except Exception:
            pass  # the unfinished tail
    return counts, {}, [], {}


def test_mcap_topics_schemas_and_counts(compare_run):
    counts, schemas, attachments, metadata = read_mcap(compare_run / "track.mcap")
    steps = 6283
    for topic, name in EXPECTED.items():
        if topic == "/log":
            continue  # no warnings on the default run
        assert schemas[topic] == name, topic
    for topic in PER_STEP:
        assert counts[topic] == steps + 1, (topic, counts[topic])  # the start pose, then every step
    assert counts["/scene"] == 1 and counts["/A/robot_description"] == 1
    assert counts["/handle/trail"] == (steps + 1 + 49) // 50
    assert sorted(attachments) == ["A.urdf", "B.urdf"]
    assert metadata["device"]["name"] == "HD2 reference"
    assert metadata["track"]["controller"] == "admissible"


def first_messages(path, topics):
    out = {}
    for topic, _, decoded, _ in read_all(path):
        if topic in topics and topic not in out:
            out[topic] = decoded
    return out


def test_tf_has_every_frame_and_metrics_are_plottable(compare_run):
    m = first_messages(compare_run / "track.mcap", {"/tf", "/metrics", "/joints", "/A/robot_description", "/scene"})
    children = {t.child_frame_id: t.parent_frame_id for t in m["/tf"].transforms}
    for arm in "AB":
        assert {f"{arm}/base", f"{arm}/tip"} | {f"{arm}/q{i}_link" for i in range(1, 7)} <= set(children)
        # One tree: each link's parent is the previous link, as in the URDF.
        assert children[f"{arm}/base"] == "world" and children[f"{arm}/q1_link"] == f"{arm}/base"
        assert children[f"{arm}/tip"] == f"{arm}/q6_link"
    assert "handle" in children
    q = m["/tf"].transforms[0].rotation
    assert abs(q.x**2 + q.y**2 + q.z**2 + q.w**2 - 1) < 1e-12
    for key in ("tracking_error", "closure_error_midpoint", "closure_error_axis_angle",
                "closure_error_attachment", "sigma_min", "condition"):
        assert isinstance(m["/metrics"][key], float), key
    assert len(m["/joints"].joints) == 12 and all(j.HasField("position") for j in m["/joints"].joints)
    # The URDF on the topic names its links as the /tf frames and has visuals.
    urdf = ET.fromstring(m["/A/robot_description"]["data"])
    links = {link.get("name") for link in urdf.iter("link")}
    assert links == {"A/base", "A/tip"} | {f"A/q{i}_link" for i in range(1, 7)}
    assert len(list(urdf.iter("visual"))) >= 6
    # The scene draws every link of both arms on its /tf frame, the handle and the desired path.
    frames = {e.frame_id for e in m["/scene"].entities}
    drawn = {link.get("name") for link in urdf.iter("link") if link.find("visual") is not None}
    assert len(drawn) >= 6 and drawn <= frames and "handle" in frames
    path = next(e for e in m["/scene"].entities if e.id == "desired_path")
    assert len(path.lines[0].points) > 100


def test_desired_is_the_desired_pose(compare_run):
    """`/handle/desired` carries the trajectory's point (identity orientation), not the actual pose."""
    desired = [d for t, _, d, _ in read_all(compare_run / "track.mcap") if t == "/handle/desired"]
    metrics = [d for t, _, d, _ in read_all(compare_run / "track.mcap") if t == "/metrics"]
    for d, m in zip(desired[::500], metrics[::500]):
        p = d.pose.position
        assert (p.x, p.y, p.z) == (m["x_desired"]["x"], m["x_desired"]["y"], m["x_desired"]["z"])
        assert d.pose.orientation.w == 1.0


def test_paper_run_logs_the_loop_opening(compare_run):
    logs = [d for t, _, d, _ in read_all(compare_run / "track_paper.mcap") if t == "/log"]
    assert any("loop opened" in d.message and d.level == 3 for d in logs), logs  # 3 = WARNING


def test_schema_check_can_fail():
    """The checkers reject what Foxglove rejects: a type list, a null."""
    with pytest.raises(AssertionError):
        check_json_schema({"type": "object", "properties": {"c": {"type": ["number", "null"]}}})
    with pytest.raises(AssertionError):
        check_json_message({"c": None}, {"type": "object", "properties": {"c": {"type": "number"}}})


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


# A run that lasts well past the signal (~12 s here at ~33 k steps/s) and whose log estimate
# (1 kB a step, ~380 MB) fits on a small CI disk: at 3600 s the run's disk check refused to start on
# a machine with 1.5 GiB free in /tmp, and these tests failed there.
LONG_RUN = "400"


def test_sigint_finishes_the_file(tmp_path):
    p = subprocess.Popen([HD2, "track", "--trajectory", "hold", "--duration", LONG_RUN, "--quiet", "--out", str(tmp_path)],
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


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP])
def test_sigterm_and_sighup_finish_the_file_too(tmp_path, sig):
    """Issue 14: only SIGINT was handled; a service manager's SIGTERM or a closed terminal's
    SIGHUP left a file without its footer. Now they end the run as Ctrl-C does."""
    p = subprocess.Popen([HD2, "track", "--trajectory", "hold", "--duration", LONG_RUN, "--quiet", "--out", str(tmp_path)],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(1.5)
    p.send_signal(sig)
    _, err = p.communicate(timeout=60)
    assert p.returncode == 130, err
    counts, *_ = read_mcap(tmp_path / "track.mcap")  # complete: summary and footer
    assert counts["/metrics"] > 100
    assert json.loads((tmp_path / "summary.json").read_text())["admissible"]["interrupted"] is True


def test_killed_run_stays_readable_up_to_the_last_chunk(tmp_path):
    """Issue 14: after SIGKILL the standard reader (make_reader(...).iter_messages(), summary
    first) yielded 0 messages. A log is now written as `track.mcap.partial`, a valid MCAP at every
    instant (each chunk ends with a checkpoint record holding a provisional footer, and the bytes
    reach the file in an order that never leaves it without one — the first version overwrote the
    old footer in place, and a kill during that write failed this test in CI), renamed to
    `track.mcap` only when complete; the next run into the folder removes the leftover. The
    Rust unit test `a_kill_at_any_page_of_any_write_leaves_a_valid_file` replays every write."""
    p = subprocess.Popen([HD2, "track", "--trajectory", "hold", "--duration", LONG_RUN, "--quiet", "--out", str(tmp_path)],
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    time.sleep(1.5)
    p.kill()
    p.wait(timeout=30)
    assert not (tmp_path / "track.mcap").exists()  # the final name only for a complete file
    partial = tmp_path / "track.mcap.partial"
    counts, schemas, attachments, metadata = read_mcap(partial)  # the standard reader, every message decoded
    assert counts.get("/metrics", 0) >= 250  # at least one flushed chunk (every 250 steps)
    assert {"A.urdf", "B.urdf"} <= set(attachments) and "device" in metadata
    with open(partial, "rb") as f:
        assert sum(1 for _ in make_reader(f).iter_messages()) == sum(counts.values())
    r = run("track", "--trajectory", "hold", "--duration", "0.3", "--quiet", "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    assert not partial.exists()
    assert read_mcap(tmp_path / "track.mcap")[0]["/metrics"] > 100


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


def test_foxglove_layout_names_what_the_logs_have(compare_run, tmp_path):
    """examples/foxglove_layout.json: every panel of the layout tree is configured, every topic
    it shows is in a log, and every plotted /metrics field is in the metrics schema."""
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    layout = json.load(open(os.path.join(root, "examples", "foxglove_layout.json")))

    def leaves(node):
        return [node] if isinstance(node, str) else leaves(node["first"]) + leaves(node["second"])

    assert set(leaves(layout["layout"])) == set(layout["configById"])
    r = run("workspace", "--resolution", "0.08", "--quiet", "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    topics = {t for t, *_ in read_all(compare_run / "track.mcap")} | {t for t, *_ in read_all(tmp_path / "workspace.mcap")}
    scene = layout["configById"]["3D!hd2scene"]
    assert set(scene["topics"]) <= topics
    assert layout["configById"]["RosOut!log"]["topicToRender"] == "/log"
    with open(compare_run / "track.mcap", "rb") as f:
        schema = next(json.loads(s.data) for s in make_reader(f).get_summary().schemas.values() if s.name == "hd2.TrackMetrics")
    for key, cfg in layout["configById"].items():
        for p in cfg.get("paths", []):
            topic, field = p["value"].split(".", 1)
            assert topic == "/metrics" and field in schema["properties"], p["value"]


def test_an_output_folder_holds_one_run(tmp_path):
    """A re-run removes what the earlier run wrote (the stale track_paper.mcap of a --compare
    run), keeps the user's own files, and its last line names every file it wrote."""
    (tmp_path / "notes.txt").write_text("mine")
    r = run("track", "--trajectory", "hold", "--duration", "0.05", "--compare", "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "track_paper.mcap").exists()
    r = run("track", "--trajectory", "hold", "--duration", "0.05", "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    assert not (tmp_path / "track_paper.mcap").exists()
    assert (tmp_path / "notes.txt").read_text() == "mine"
    last = r.stdout.strip().splitlines()[-1]
    assert last.startswith("wrote ")
    listed = last.split(": ", 1)[1].split(", ")
    on_disk = sorted(p.name for p in tmp_path.iterdir() if p.name not in ("notes.txt", ".hd2-run"))
    assert sorted(listed) == on_disk and "track.mcap" in listed and "fig5_trajectory.png" in listed


def test_memory_budget_is_checked_before_the_run(tmp_path):
    """Issue 14: a run too large for the machine aborted on allocation (or was OOM-killed); its
    memory is now estimated from its size first and refused with exit 2, naming the estimate,
    the limit and the escape (--max-memory)."""
    r = run("track", "--quiet", "--out", str(tmp_path), "--max-memory", "0.001")
    assert r.returncode == 2 and "exceeds the --max-memory limit" in r.stderr and "GiB" in r.stderr, r.stderr
    assert not (tmp_path / "track.mcap").exists() and not (tmp_path / "track.mcap.partial").exists()
    r = run("workspace", "--quiet", "--out", str(tmp_path / "w"), "--max-memory", "0.0001")
    assert r.returncode == 2 and "the sweep's poses" in r.stderr, r.stderr
    r = run("track", "--quiet", "--out", str(tmp_path), "--max-memory", "nan")
    assert r.returncode == 2 and "--max-memory" in r.stderr
    # A run far beyond this machine (1.8e8 steps) is refused before it starts. Its memory is
    # flat now (the log streams, the figures keep at most 20 000 records a run), so what it
    # cannot have is the ~180 GB of log: refused naming the disk's free space and the folder
    # (checked where the disk has less than that free).
    if shutil.disk_usage(tmp_path).free > 180e9:
        return
    r = run("track", "--trajectory", "hold", "--duration", "90000", "--compare", "--quiet", "--out", str(tmp_path / "big"))
    assert r.returncode == 2 and "free on the disk of" in r.stderr and str(tmp_path) in r.stderr, r.stderr
    assert not (tmp_path / "big").exists()
