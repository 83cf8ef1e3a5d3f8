"""Every URDF of a corpus of real robots imports: the 69 files of example-robot-data 6.0.0 (the
Pinocchio team's set, on PyPI; robots by Universal Robots, Franka, PAL, Willow Garage,
Rethink, IIT, Unitree, ANYbotics, …). For each file, the chain from its root link to its
deepest link loads — materials, textures without file names, gazebo and transmission tags are
ignored, mimic joints follow their masters — and matches an independent forward kinematics
written here from the XML (numpy), with its Jacobian against central differences."""

import glob
import os
import sysconfig
import xml.etree.ElementTree as ET

import numpy as np
import pytest

import hd2

ROOTS = [sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]]
CORPUS = sorted({p for r in ROOTS for p in glob.glob(os.path.join(r, "cmeel.prefix", "share", "example-robot-data", "robots", "**", "*.urdf"), recursive=True)})


def rpy(r, p, y):
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    return rz @ ry @ rx


def transform(rot=np.eye(3), trans=np.zeros(3)):
    t = np.eye(4)
    t[:3, :3], t[:3, 3] = rot, trans
    return t


def axis_angle(axis, angle):
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k


def nums(el, key, default):
    return np.array([float(v) for v in el.get(key).split()]) if el is not None and el.get(key) else np.array(default, float)


def chain(path):
    """(root link, deepest link, joints along the chain) of a file."""
    robot = ET.parse(path).getroot()
    joints = robot.findall("joint")
    parent_of = {j.find("child").get("link"): j for j in joints}
    links = [l.get("name") for l in robot.findall("link")]
    roots = [l for l in links if l not in parent_of]
    if not roots or not joints:
        return None
    depth = {}
    for link in links:
        d, cur = 0, link
        while cur in parent_of:
            cur = parent_of[cur].find("parent").get("link")
            d += 1
        depth[link] = (d, cur)
    tip = max((l for l in links if depth[l][1] == roots[0]), key=lambda l: depth[l][0])
    path_joints, cur = [], tip
    while cur in parent_of:
        j = parent_of[cur]
        path_joints.append(j)
        cur = j.find("parent").get("link")
    return roots[0], tip, path_joints[::-1]


def reference_forward(joints, names, q):
    """The tip pose from the XML alone: origins, axes, joint types and mimic relations."""
    value = dict(zip(names, q))
    t = np.eye(4)
    for j in joints:
        o = j.find("origin")
        t = t @ transform(rpy(*nums(o, "rpy", [0, 0, 0])), nums(o, "xyz", [0, 0, 0]))
        kind = j.get("type")
        if kind == "fixed":
            continue
        m = j.find("mimic")
        v = value[j.get("name")] if m is None else float(m.get("multiplier", 1)) * value[m.get("joint")] + float(m.get("offset", 0))
        axis = nums(j.find("axis"), "xyz", [1, 0, 0])
        axis = axis / np.linalg.norm(axis)
        t = t @ (transform(axis_angle(axis, v)) if kind in ("revolute", "continuous") else transform(trans=axis * v))
    return t


def test_the_corpus_is_there():
    assert len(CORPUS) >= 60, CORPUS


@pytest.mark.parametrize("path", CORPUS, ids=[os.path.basename(p) for p in CORPUS])
def test_every_file_imports_and_matches_an_independent_fk(path):
    found = chain(path)
    if found is None:
        pytest.skip("no joints (an include-only stub)")
    base, tip, joints = found
    arm = hd2.Arm.from_urdf(path, base, tip)
    movable = [j for j in joints if j.get("type") != "fixed"]
    mimic = [j for j in movable if j.find("mimic") is not None]
    assert arm.dof == len(movable) - len(mimic) + len({m.find("mimic").get("joint") for m in mimic} - {j.get("name") for j in movable})
    rng = np.random.default_rng(len(path))
    for _ in range(3):
        q = rng.uniform(-1.0, 1.0, arm.dof)
        expected = reference_forward(joints, arm.joint_names, q)
        assert np.allclose(arm.forward(q), expected, atol=1e-12), path
        if arm.dof:
            j = arm.jacobian(q, frame="aligned")
            h = 1e-6
            fd = np.column_stack([(arm.forward(q + h * e)[:3, 3] - arm.forward(q - h * e)[:3, 3]) / (2 * h) for e in np.eye(arm.dof)])
            assert np.allclose(j[3:], fd, atol=1e-7), path
