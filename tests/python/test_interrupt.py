"""Ctrl-C from Python (issue 14): a long hd2.track or Device.workspace raised nothing until the
native call returned (13.9 s in one case). Now the native loops check Python's signals and
raise KeyboardInterrupt within a fraction of a second. Each case runs in a child interpreter
that gets a real SIGINT."""

import os
import signal
import subprocess
import sys
import time

import pytest

SCRIPTS = {
    # 150 s of simulation at dt = 1e-4: over ten seconds of native work uninterrupted.
    "track": "hd2.track(duration=150.0, dt=1e-4)",
    # A 3 mm grid over a ±0.2 m box: 2.4 million poses, about ten seconds uninterrupted.
    "workspace": (
        "c = dev.handle_pose(0, dev.home[0])[:3, 3]\n"
        "dev.workspace(c - 0.2, c + 0.2, 0.003)"
    ),
    # Issue 25: these two ignored Ctrl-C (27 s and 38 s runs). ~300 000 poses with a
    # sensitivity each; a million handle axes from home.
    "tolerance_workspace": (
        "c = dev.handle_pose(0, dev.home[0])[:3, 3]\n"
        "dev.tolerance_workspace(c - 0.1, c + 0.1, 0.003)"
    ),
    "orientation_workspace": (
        "c = dev.handle_pose(0, dev.home[0])[:3, 3]\n"
        "dev.orientation_workspace(c, tilt=0.5, count=1_000_000)"
    ),
}


@pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")
@pytest.mark.parametrize("name", sorted(SCRIPTS))
def test_ctrl_c_raises_keyboard_interrupt_promptly(name):
    code = (
        "import sys, time, hd2\n"
        "dev = hd2.Device.hd2()\n"
        "print('started', flush=True)\n"
        "t0 = time.perf_counter()\n"
        "try:\n"
        + "".join(f"    {line}\n" for line in SCRIPTS[name].splitlines())
        + "    print('finished', flush=True)\n"
        "except KeyboardInterrupt:\n"
        "    print(f'interrupted {time.perf_counter() - t0:.3f}', flush=True)\n"
    )
    p = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert p.stdout is not None
    assert p.stdout.readline().strip() == "started"
    time.sleep(1.0)
    sent = time.perf_counter()
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=60)
    waited = time.perf_counter() - sent
    assert "interrupted" in out, (out, err)
    assert waited < 3.0, f"KeyboardInterrupt took {waited:.2f} s"


@pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")
@pytest.mark.parametrize("sig,expect", [(signal.SIGINT, "KeyboardInterrupt"), (signal.SIGTERM, None)])
def test_in_process_cli_gives_the_signals_back(sig, expect):
    """Issue 25: after one in-process `cli_main` (what the pip `hd2` command runs), Ctrl-C no
    longer raised KeyboardInterrupt and SIGTERM no longer ended the process."""
    code = (
        "import os, signal, sys, time, hd2._hd2 as h\n"
        "assert h.cli_main(['hd2', 'info']) == 0\n"
        "try:\n"
        "    print('ran', flush=True)\n"  # inside the try: a signal right after it is caught too
        "    time.sleep(30)\n"
        "except KeyboardInterrupt:\n"
        "    print('KeyboardInterrupt', flush=True)\n"
        "    sys.exit(3)\n"
    )
    p = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert p.stdout is not None
    while True:
        line = p.stdout.readline()
        assert line, p.communicate(timeout=10)
        if line.strip() == "ran":
            break
    p.send_signal(sig)
    out, err = p.communicate(timeout=20)
    if expect:
        assert p.returncode == 3 and expect in out, (p.returncode, out, err)
    else:
        assert p.returncode == -sig, (p.returncode, out, err)


@pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_the_pip_command_stops_a_run_and_finishes_its_files(tmp_path, sig):
    """The pip `hd2` command (in process) stops on Ctrl-C and SIGTERM as the binary does: exit
    130 and a complete log."""
    out_dir = tmp_path / "run"
    code = (
        "import sys\n"
        "from hd2.cli import main\n"
        f"main(['track', '--duration', '400', '--quiet', '--out', {str(out_dir)!r}])\n"
    )
    p = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 60
    while not (out_dir / "track.mcap.partial").exists():
        assert p.poll() is None and time.time() < deadline, p.communicate()
        time.sleep(0.05)
    time.sleep(1.0)
    p.send_signal(sig)
    out, err = p.communicate(timeout=60)
    assert p.returncode == 130, (out, err)
    assert (out_dir / "track.mcap").exists() and not (out_dir / "track.mcap.partial").exists()
    from mcap.reader import make_reader

    with open(out_dir / "track.mcap", "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None and summary.statistics.message_count > 100


@pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")
@pytest.mark.parametrize("reader", ["Arm.from_urdf", "Device.from_toml"])
def test_ctrl_c_interrupts_a_large_urdf_read(tmp_path, reader):
    """Issue 25: `Arm.from_urdf` ignored Ctrl-C. A URDF near the 16 MiB limit (a 50 000-link
    chain, seconds to parse) is read on a thread of its own while the caller watches the signals:
    KeyboardInterrupt comes at once, from `Arm.from_urdf` and from a device file naming it."""
    n = 50_000
    parts = ['<robot name="big">']
    parts += [f'<link name="l{i}"><visual><geometry><box size="0.1 0.1 0.1"/></geometry></visual></link>'
              for i in range(n + 1)]
    parts += [f'<joint name="j{i}" type="revolute"><parent link="l{i}"/><child link="l{i + 1}"/>'
              f'<origin xyz="0 0 0.1" rpy="0 0 0"/><axis xyz="0 0 1"/>'
              f'<limit lower="-1" upper="1" effort="1" velocity="1"/></joint>' for i in range(n)]
    parts.append("</robot>")
    urdf = tmp_path / "big.urdf"
    urdf.write_text("\n".join(parts))
    assert urdf.stat().st_size < 16 << 20
    device = tmp_path / "big.toml"
    device.write_text(
        'name = "big"\n'
        f'[[arms]]\nname = "A"\nurdf = "big.urdf"\nbase_link = "l0"\ntip_link = "l{n}"\n'
        f'[[arms]]\nname = "B"\nurdf = "big.urdf"\nbase_link = "l0"\ntip_link = "l{n}"\n'
    )
    call = (f"hd2.Arm.from_urdf({str(urdf)!r}, 'l0', 'l{n}')" if reader == "Arm.from_urdf"
            else f"hd2.Device.from_toml({str(device)!r})")
    code = (
        "import time, hd2\n"
        "print('started', flush=True)\n"
        "t0 = time.perf_counter()\n"
        "try:\n"
        f"    {call}\n"
        "    print(f'finished {time.perf_counter() - t0:.3f}', flush=True)\n"
        "except KeyboardInterrupt:\n"
        "    print(f'interrupted {time.perf_counter() - t0:.3f}', flush=True)\n"
        "except Exception as e:\n"
        "    print(f'failed {type(e).__name__} {time.perf_counter() - t0:.3f}', flush=True)\n"
    )
    p = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert p.stdout is not None
    assert p.stdout.readline().strip() == "started"
    time.sleep(0.5)  # the XML alone takes ~2 s to parse (the chain is then refused: > 512 joints)
    sent = time.perf_counter()
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=60)
    waited = time.perf_counter() - sent
    assert "interrupted" in out, (out, err)
    assert waited < 1.5, f"KeyboardInterrupt took {waited:.2f} s"
