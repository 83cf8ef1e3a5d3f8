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
