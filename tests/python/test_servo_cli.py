"""`hd2 servo` end to end (issue 12): the summary, the MCAP log read back and checked against
its schemas (every /servo message, the mechanism on /tf), the latency figure, --unthrottled,
and bad arguments. No timing is asserted (that is the benchmarks' job)."""

import json
import os
import subprocess
import time

import numpy as np
import pytest
from mcap_check import read_all

HD2 = os.environ.get("HD2_BIN") or os.path.join(
    os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))), "target", "release", "hd2"
)


def run(*args):
    assert os.path.exists(HD2), f"build the CLI first (cargo build --release -p hd2-cli): {HD2}"
    return subprocess.run([HD2, *args], capture_output=True, text=True, timeout=600)


@pytest.fixture(scope="module")
def servo_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("servo")
    r = run("servo", "--duration", "1.6", "--wait", "spin", "--squeeze", "1.5", "--json", "--out", str(out))
    assert r.returncode == 0, r.stderr
    return out, json.loads(r.stdout)


def test_summary(servo_run):
    out, s = servo_run
    assert s == json.loads((out / "summary.json").read_text())
    assert s["cycles"] == 1600 and not s["interrupted"]
    assert s["options"] == {"rate_hz": 1000.0, "duration": 1.6, "wait": "spin", "unthrottled": False,
                            "squeeze": 1.5}
    c = s["compute_us"]
    assert 0 < c["p50"] <= c["p99"] <= c["max"]
    assert s["max_pose_error"] < 1e-9 and s["max_closure_residual"] < 1e-12
    assert 0 < s["contact_cycles"] < 1600
    assert s["sustainable_rate_hz"] > 0 and s["achieved_rate_hz"] > 0
    assert s["scene"]["wall_normal"] == [0.0, 0.0, 1.0]
    assert sorted(p.name for p in out.iterdir()) == [".hd2-run", "latency.png", "latency.svg", "servo.mcap",
                                                      "summary.json"]


def test_mcap_log(servo_run):
    out, s = servo_run
    msgs = read_all(out / "servo.mcap")
    servo = [d for topic, _, d, _ in msgs if topic == "/servo"]
    assert len(servo) == 1600
    tf = [d for topic, _, d, _ in msgs if topic == "/tf"]
    assert 390 <= len(tf) <= 410  # the mechanism at 250 Hz
    schemas = {topic: name for topic, name, _, _ in msgs}
    assert schemas["/servo"] == "hd2.ServoCycle" and schemas["/tf"] == "foxglove.FrameTransforms"
    # The logged force is the wall + spring at the logged point: contacts push up (+z).
    contacts = [m for m in servo if m["in_contact"]]
    assert len(contacts) == s["contact_cycles"]
    assert all(m["force"]["z"] > 0 for m in contacts)
    assert all(len(m["torques"]) == 6 and all(np.isfinite(m["torques"])) for m in servo)
    times = [m["compute_us"] for m in servo]
    assert max(times) == pytest.approx(s["compute_us"]["max"], rel=1e-9)


def test_killed_servo_run_keeps_all_but_the_last_second(tmp_path):
    """Issue 25: `hd2 servo` kept every cycle in memory (395 MB at 1e6 cycles) and wrote its
    log after the loop, so a kill lost the whole run. The loop now hands its cycles to a logging
    thread at least every 0.25 s, and the log is checkpointed every 0.5 s: killed (SIGKILL)
    after 3 s, `servo.mcap.partial` opens with the standard reader and holds every cycle from
    the first on, up to less than a second before the kill."""
    p = subprocess.Popen([HD2, "servo", "--duration", "120", "--wait", "sleep", "--quiet", "--out", str(tmp_path)],
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    started = time.monotonic()
    time.sleep(3.0)
    p.kill()
    ran = time.monotonic() - started
    p.wait(timeout=30)
    assert not (tmp_path / "servo.mcap").exists()
    msgs = read_all(tmp_path / "servo.mcap.partial")
    times = [t / 1e9 for topic, _, _, t in msgs if topic == "/servo"]
    assert times, "no cycle logged"
    # Every cycle from the first, in order, none missing (1 kHz).
    assert [round(t * 1000) for t in times] == list(range(len(times)))
    # Up to less than a second before the kill; 0.5 s more for the process's start-up.
    assert times[-1] >= ran - 1.0 - 0.5, (times[-1], ran)
    assert any(topic == "/tf" for topic, _, _, _ in msgs)


def test_unthrottled(tmp_path):
    r = run("servo", "--duration", "0.3", "--unthrottled", "--quiet", "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["options"]["unthrottled"] and s["deadline_misses"] == 0
    assert s["lateness_us"]["max"] == 0.0
    assert s["sustainable_rate_hz"] == s["achieved_rate_hz"]
    # The log kept up (an unthrottled loop waits for it rather than drop a chunk).
    assert s["unlogged_cycles"] == 0 and s["rig_wait_s"] >= 0
    servo = [d for topic, _, d, _ in read_all(tmp_path / "servo.mcap") if topic == "/servo"]
    assert len(servo) == s["cycles"] == 300


@pytest.mark.parametrize("args,message,code", [
    (["--rate", "0"], "--rate must be in", 2),
    # Issue 25: these panicked (an instant plus a period overflowed; a period past Duration).
    (["--rate", "1e-19"], "--rate must be in", 2),
    (["--rate", "1e-300"], "--rate must be in", 2),
    (["--rate", "1e-19", "--unthrottled"], "--rate must be in", 2),
    (["--duration", "nan"], "--duration must be a positive", 2),
    (["--duration", "1e6"], "cycles: at most 1e7", 2),
    # A bad value is a bad argument (exit 2, issue 25), now bounded above too (1e7 N/m).
    (["--spring-stiffness", "-1"], "stiffnesses must be in [0, 1e7] N/m", 2),
    (["--spring-stiffness", "1e308"], "stiffnesses must be in [0, 1e7] N/m", 2),
    (["--trajectory", "/nonexistent.csv"], "nonexistent.csv", 1),
])
def test_bad_arguments(tmp_path, args, message, code):
    r = run("servo", "--quiet", "--out", str(tmp_path), *args)
    assert r.returncode == code and message in r.stderr, r.stderr


def test_unknown_wait_is_a_usage_error(tmp_path):
    r = run("servo", "--wait", "nap", "--out", str(tmp_path))
    assert r.returncode == 2 and "unknown wait 'nap'" in r.stderr, r.stderr


def test_foxglove_servo_layout_names_what_the_log_has(servo_run):
    """examples/foxglove_servo_layout.json (issue 24 item 5): every panel of the layout tree is
    configured, every 3D topic is in servo.mcap, every plotted /servo field is in its schema."""
    from mcap.reader import make_reader

    out, _ = servo_run
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    layout = json.load(open(os.path.join(root, "examples", "foxglove_servo_layout.json"), encoding="utf-8"))

    def leaves(node):
        return [node] if isinstance(node, str) else leaves(node["first"]) + leaves(node["second"])

    assert set(leaves(layout["layout"])) == set(layout["configById"])
    with_messages = {t for t, *_ in read_all(out / "servo.mcap")}
    assert set(layout["configById"]["3D!hd2scene"]["topics"]) <= with_messages
    with open(out / "servo.mcap", "rb") as f:
        summary = make_reader(f).get_summary()
    channels = {c.topic for c in summary.channels.values()}
    assert layout["configById"]["RosOut!log"]["topicToRender"] in channels  # warnings only
    schema = next(json.loads(s.data) for s in summary.schemas.values() if s.name == "hd2.ServoCycle")
    plotted = [p["value"] for cfg in layout["configById"].values() for p in cfg.get("paths", [])]
    assert plotted
    for value in plotted:
        topic, *path = value.split(".")
        assert topic == "/servo", value
        node = schema
        for key in path:
            node = node["properties"][key]
        assert node["type"] in ("number", "integer"), value
