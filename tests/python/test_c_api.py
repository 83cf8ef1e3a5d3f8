"""The C API (issue 24, item 1) from the outside: the installed header, libraries, pkg-config
file and CMake package (scripts/install-c) build the C and C++ examples with the system
compiler, and their servo loops print the pose and torques that Python's hd2.Servo computes
for the same readings and wrenches (to 1e-15: the same core, printed round-trip exact).

The test command installs into target/c-install and sets HD2_C_PREFIX; run alone, the module
installs into a temporary prefix itself."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import hd2

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples"


@pytest.fixture(scope="module")
def prefix(tmp_path_factory):
    given = os.environ.get("HD2_C_PREFIX")
    if given:
        p = Path(given)
    else:
        p = tmp_path_factory.mktemp("c-install")
        subprocess.run([str(ROOT / "scripts" / "install-c"), str(p)], check=True, timeout=1800)
    for f in ["include/hd2.h", "lib/libhd2_c.so", "lib/libhd2_c.a", "lib/pkgconfig/hd2.pc",
              "lib/cmake/hd2/hd2Config.cmake", "lib/cmake/hd2/hd2ConfigVersion.cmake"]:
        assert (p / f).is_file(), f"{f} not installed in {p}"
    return p


def pkg_config(prefix, *args):
    env = dict(os.environ, PKG_CONFIG_PATH=str(prefix / "lib" / "pkgconfig"))
    r = subprocess.run(["pkg-config", *args, "hd2"], capture_output=True, text=True, env=env)
    assert r.returncode == 0, r.stderr
    return r.stdout.split()


def build(compiler, source, out, prefix, *std):
    flags = pkg_config(prefix, "--cflags", "--libs")
    cmd = [compiler, *std, "-Wall", "-Wextra", "-Werror", str(source), *flags,
           f"-Wl,-rpath,{prefix / 'lib'}", "-lm", "-o", str(out)]
    r = subprocess.run(cmd, capture_output=True, text=True)
    assert r.returncode == 0, f"{' '.join(cmd)}\n{r.stderr}"
    return out


def cycles(stdout):
    """The 'step K pose <16> tau <n>' lines: {K: (pose (4, 4), tau)}."""
    out = {}
    for line in stdout.splitlines():
        if not line.startswith("step "):
            continue
        words = line.split()
        k, pose_at, tau_at = int(words[1]), words.index("pose"), words.index("tau")
        pose = np.array([float(x) for x in words[pose_at + 1:tau_at]]).reshape(4, 4)
        out[k] = (pose, np.array([float(x) for x in words[tau_at + 1:]]))
    return out


def sweep(home, k):
    """The examples' simulated encoders: a sweep about home, the same arithmetic as the C."""
    d = 2e-3 * float((k % 20) - 10) / 10.0
    factors = [1.0, 0.0, -1.0, 0.0, 0.5, 0.0]
    return np.array([h + d * factors[i % 6] for i, h in enumerate(home)])


def actives(dev, q):
    return np.concatenate([np.asarray(qk)[arm.active] for arm, qk in zip(dev.arms, q)])


def python_loop(dev, steps, wrench_of):
    """hd2.Servo on the examples' readings; wrench_of(k, pose) -> the cycle's wrench, from
    the pose of a step with no wrench (as the C++ example's getPosition/setForce split)."""
    probe, servo = hd2.Servo(dev), hd2.Servo(dev)
    home = actives(dev, dev.home)
    out = {}
    for k in range(steps):
        a = sweep(home, k)
        p0, _ = probe.step(a, np.zeros(6))
        pose, tau = servo.step(a, wrench_of(k, p0))
        out[k] = (pose.copy(), tau.copy())
    return out


def assert_same(c_run, py_run, what):
    assert c_run and sorted(c_run) == sorted(py_run), what
    for k, (pose, tau) in py_run.items():
        cp, ct = c_run[k]
        assert np.abs(cp - pose).max() <= 1e-15, f"{what}: pose at step {k}"
        assert ct.shape == tau.shape and np.abs(ct - tau).max() <= 1e-15, f"{what}: torques at step {k}"


def c_wrench(k, _pose):
    s = float(k % 4 + 1)
    return [0.0, 0.01 * s, 0.0, 0.5 * s, -1.0, 2.0]


def spring_wrench():
    """The C++ example's virtual spring to the first cycle's point, plus a small moment."""
    home = []

    def wrench(k, pose):
        p = pose[:3, 3]
        if k == 0:
            home.append(p.copy())
        f = [-200.0 * (p[i] - home[0][i]) for i in range(3)]
        return [0.0, 0.01 * (k % 4 + 1), 0.0, *f]
    return wrench


def device_and_args(device_file, steps):
    if device_file is None:
        return hd2.Device.hd2(), []
    return hd2.Device.from_toml(EXAMPLES / device_file), [str(EXAMPLES / device_file), str(steps)]


def run(exe, args):
    r = subprocess.run([str(exe), *args], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr
    return r.stdout


@pytest.mark.parametrize("device_file", [None, "delta.toml"])
def test_c_servo_loop_equals_python(prefix, tmp_path, device_file):
    exe = build("cc", EXAMPLES / "c" / "servo_loop.c", tmp_path / "servo_loop", prefix, "-std=c99")
    steps = 20 if device_file is None else 40
    dev, args = device_and_args(device_file, steps)
    out = run(exe, args)
    assert_same(cycles(out), python_loop(dev, steps, c_wrench), f"C on {device_file or 'the HD2'}")
    # The conditioning the example reads equals the analysis at the servo's last configuration.
    servo = hd2.Servo(dev)
    for k in range(steps):
        servo.step(sweep(actives(dev, dev.home), k), c_wrench(k, None))
    a = dev.analyze(servo.q)
    info = out.splitlines()[-2].split()
    assert info[0] == "info" and info[info.index("class") + 1] == "0" == str(
        ["regular", "serial", "parallel", "idle"].index(a.classification))
    assert abs(float(info[info.index("condition") + 1]) - a.condition) <= 1e-11 * a.condition
    assert info[info.index("jacobian") + 1] == f"6x{np.asarray(a.device_jacobian).shape[1]}"
    # A NaN reading fails safe: the status, the message, the torques zeroed.
    assert "bad reading: HD2_ERROR_INVALID (torques zero): active joint vector: value NaN" in out


def test_cpp_chai3d_device_equals_python(prefix, tmp_path):
    exe = build("c++", EXAMPLES / "cpp" / "chai3d_device.cpp", tmp_path / "chai3d_device", prefix,
                "-std=c++17")
    dev, _ = device_and_args(None, 30)
    out = run(exe, ["", "30"])
    assert_same(cycles(out), python_loop(dev, 30, spring_wrench()), "C++ CHAI3D-style device")


def test_find_package_in_a_scratch_cmake_project(prefix, tmp_path):
    """CMake finds the installed package (hd2::hd2, hd2::hd2_static); the three programs it
    builds print what the pkg-config builds print."""
    cmake = shutil.which("cmake", path=os.path.dirname(sys.executable)) or shutil.which("cmake")
    assert cmake, "cmake (requirements-dev.txt installs it into .venv)"
    build_dir = tmp_path / "build"
    r = subprocess.run([cmake, "-S", str(EXAMPLES / "cmake"), "-B", str(build_dir),
                        f"-DCMAKE_PREFIX_PATH={prefix}", "-DCMAKE_BUILD_TYPE=Release"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    r = subprocess.run([cmake, "--build", str(build_dir)], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    dev = hd2.Device.hd2()
    expected = python_loop(dev, 20, c_wrench)
    assert_same(cycles(run(build_dir / "servo_loop", [])), expected, "CMake, shared")
    assert_same(cycles(run(build_dir / "servo_loop_static", [])), expected, "CMake, static")
    assert_same(cycles(run(build_dir / "chai3d_device", ["", "20"])), python_loop(dev, 20, spring_wrench()),
                "CMake, C++")
    # The static program carries the library; the shared one needs libhd2_c.so by its SONAME.
    needed = subprocess.run(["readelf", "-d", str(build_dir / "servo_loop")], capture_output=True,
                            text=True).stdout
    assert "[libhd2_c.so]" in needed
    static = subprocess.run(["readelf", "-d", str(build_dir / "servo_loop_static")], capture_output=True,
                            text=True).stdout
    assert "libhd2_c" not in static
    # A version the package does not satisfy is refused.
    (tmp_path / "v" ).mkdir()
    (tmp_path / "v" / "CMakeLists.txt").write_text(
        "cmake_minimum_required(VERSION 3.16)\nproject(v C)\nfind_package(hd2 1.0 REQUIRED)\n")
    r = subprocess.run([cmake, "-S", str(tmp_path / "v"), "-B", str(tmp_path / "vb"),
                        f"-DCMAKE_PREFIX_PATH={prefix}"], capture_output=True, text=True, timeout=300)
    assert r.returncode != 0 and "hd2" in r.stderr
