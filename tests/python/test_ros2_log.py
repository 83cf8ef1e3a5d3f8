"""The ROS 2 companion log (issue 24, item 3): `hd2 track --ros2` writes `track_ros2.mcap`
with CDR messages and ros2msg schemas, which a ROS-free reader (mcap-ros2-support) decodes; its
TF tree equals the Foxglove log's at every step, its joint names are the whole-device URDF's,
and /robot_description is that URDF."""

import os
import subprocess
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_check import read_all
from mcap_ros2.decoder import DecoderFactory

import hd2

HD2 = os.environ.get("HD2_BIN") or os.path.join(
    os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))), "target", "release", "hd2"
)


@pytest.fixture(scope="module")
def ros2_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("ros2")
    r = subprocess.run([HD2, "track", "--duration", "0.2", "--ros2", "--quiet", "--out", str(out)],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    return out


def ros2_messages(path):
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        schemas = {c.topic: (summary.schemas[c.schema_id].name, summary.schemas[c.schema_id].encoding,
                             c.message_encoding) for c in summary.channels.values()}
        return schemas, [(c.topic, m.log_time, msg) for _, c, m, msg in reader.iter_decoded_messages()]


def test_the_ros2_file_has_ros2_types(ros2_run):
    schemas, _ = ros2_messages(ros2_run / "track_ros2.mcap")
    assert schemas == {
        "/tf": ("tf2_msgs/msg/TFMessage", "ros2msg", "cdr"),
        "/joint_states": ("sensor_msgs/msg/JointState", "ros2msg", "cdr"),
        "/robot_description": ("std_msgs/msg/String", "ros2msg", "cdr"),
    }


def test_tf_and_joints_equal_the_foxglove_log(ros2_run):
    _, msgs = ros2_messages(ros2_run / "track_ros2.mcap")
    fox = read_all(ros2_run / "track.mcap")
    fox_tf = {t: d for topic, _, d, t in fox if topic == "/tf"}
    fox_joints = {t: d for topic, _, d, t in fox if topic == "/joints"}
    ros_tf = [(t, m) for topic, t, m in msgs if topic == "/tf"]
    ros_joints = [(t, m) for topic, t, m in msgs if topic == "/joint_states"]
    assert len(ros_tf) == len(fox_tf) == len(ros_joints) == 201
    for t, m in ros_tf:
        f = fox_tf[t]
        assert len(m.transforms) == len(f.transforms)
        for a, b in zip(m.transforms, f.transforms):
            assert (a.header.frame_id, a.child_frame_id) == (b.parent_frame_id, b.child_frame_id)
            assert a.header.stamp.sec * 1_000_000_000 + a.header.stamp.nanosec == t
            tr, ro = a.transform.translation, a.transform.rotation
            assert (tr.x, tr.y, tr.z) == (b.translation.x, b.translation.y, b.translation.z)
            assert (ro.x, ro.y, ro.z, ro.w) == (b.rotation.x, b.rotation.y, b.rotation.z, b.rotation.w)
    for t, m in ros_joints:
        f = fox_joints[t]
        assert list(m.position) == [j.position for j in f.joints]


def test_joint_names_and_description_are_the_whole_device_urdf(ros2_run):
    _, msgs = ros2_messages(ros2_run / "track_ros2.mcap")
    desc = [m.data for topic, _, m in msgs if topic == "/robot_description"]
    dev = hd2.Device.hd2()
    assert desc == [dev.to_urdf()]
    moving = [j.get("name") for j in ET.fromstring(desc[0]).findall("joint") if j.get("type") != "fixed"]
    names = next(m.name for topic, _, m in msgs if topic == "/joint_states")
    assert list(names) == moving == [f"{a.name}.{n}" for a in dev.arms for n in a.joint_names]
    # Every /tf child frame is a URDF link, and the tree is the URDF's (one parent each).
    links = {link.get("name") for link in ET.fromstring(desc[0]).findall("link")}
    tf = next(m for topic, _, m in msgs if topic == "/tf")
    assert {x.child_frame_id for x in tf.transforms} <= links
    assert len({x.child_frame_id for x in tf.transforms}) == len(tf.transforms)
    assert np.isfinite([x.transform.translation.x for x in tf.transforms]).all()


def test_servo_writes_the_ros2_file_too(tmp_path):
    r = subprocess.run([HD2, "servo", "--duration", "0.05", "--unthrottled", "--ros2", "--quiet",
                        "--out", str(tmp_path)], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    schemas, msgs = ros2_messages(tmp_path / "servo_ros2.mcap")
    assert schemas["/tf"] == ("tf2_msgs/msg/TFMessage", "ros2msg", "cdr")
    fox = {t for topic, _, _, t in read_all(tmp_path / "servo.mcap") if topic == "/tf"}
    ros = {t for topic, t, _ in msgs if topic == "/tf"}
    assert ros == fox and ros, "the ROS 2 file has a /tf wherever the Foxglove log has one"
