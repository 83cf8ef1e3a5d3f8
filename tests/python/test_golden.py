"""The Python results are the CLI's results: one typed model in the core, serialised once.

`dev.analyze(q).to_dict()` equals `hd2 analyze --json` key for key, and both equal the golden
record in tests/golden (taken before the typed-result refactor); `hd2.track` gives the golden
summary numbers of `hd2 track --compare`."""

import json
import math
import os
import subprocess

import hd2

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
GOLDEN = os.path.join(ROOT, "tests", "golden")
HD2 = os.environ.get("HD2_BIN") or os.path.join(ROOT, "target", "release", "hd2")
VOLATILE = {"wall_time_s", "steps_per_second", "poses_per_second"}


def same(got, want, path="", errors=None):
    """Structural equality; numbers to 1e-12 relative; JSON's null equals an infinite float."""
    errors = [] if errors is None else errors
    if isinstance(want, dict):
        assert isinstance(got, dict), path
        for k in set(got) | set(want):
            if k in VOLATILE:
                continue
            if k not in got or k not in want:
                errors.append(f"{path}.{k}: only in {'got' if k in got else 'golden'}")
            else:
                same(got[k], want[k], f"{path}.{k}", errors)
    elif isinstance(want, list):
        if not isinstance(got, list) or len(got) != len(want):
            errors.append(f"{path}: {got!r} vs {want!r}")
        else:
            for i, (g, w) in enumerate(zip(got, want)):
                same(g, w, f"{path}[{i}]", errors)
    elif want is None and isinstance(got, float) and math.isinf(got):
        pass
    elif isinstance(want, bool) or isinstance(want, str) or want is None:
        if got != want:
            errors.append(f"{path}: {got!r} != {want!r}")
    elif isinstance(want, (int, float)):
        if not (got == want or abs(got - want) <= 1e-15 + 1e-12 * max(abs(got), abs(want))):
            errors.append(f"{path}: {got!r} != {want!r}")
    return errors


def golden(case, name):
    with open(os.path.join(GOLDEN, case, name)) as f:
        return json.load(f)


def test_analyze_to_dict_is_the_cli_json():
    dev = hd2.Device.hd2()
    want = golden("analyze", "stdout.json")
    q = [arm["q"] for arm in want["arms"]]
    got = dev.analyze(q).to_dict()
    assert same(got, want) == []
    cli = subprocess.run([HD2, "analyze", "--joints", ";".join(",".join(repr(x) for x in qk) for qk in q), "--json"],
                         capture_output=True, text=True, timeout=120)
    assert cli.returncode == 0, cli.stderr
    assert same(got, json.loads(cli.stdout)) == []


def test_track_summary_is_the_cli_summary():
    want = golden("track", "summary.json")
    for controller in ("admissible", "paper"):
        got = hd2.track(controller=controller).summary
        assert same(got, want[controller], controller) == []


def test_workspace_summary_is_the_cli_summary():
    """`dev.workspace` over the CLI's default box (±0.16 m at 0.04 m) gives `hd2 workspace`'s
    golden summary."""
    import numpy as np

    dev = hd2.Device.hd2()
    c = dev.handle_pose(0, dev.home[0])[:3, 3]
    ws = dev.workspace(c - 0.16, c + 0.16, 0.04)
    assert same(ws.summary, golden("workspace", "summary.json")) == []
    table = np.genfromtxt(os.path.join(GOLDEN, "workspace", "workspace.csv"), delimiter=",", skip_header=1)
    np.testing.assert_allclose(ws.table, table, rtol=1e-12, atol=1e-15, equal_nan=True)


def test_info_is_the_cli_info_json():
    cli = subprocess.run([HD2, "info", "--json"], capture_output=True, text=True, timeout=120)
    assert cli.returncode == 0, cli.stderr
    got = hd2.Device.hd2().info()
    assert same(got, json.loads(cli.stdout)) == []
    assert same(got, golden("info_json", "stdout.json")) == []
    assert got["mobility"]["controlled"] == 5 and got["arms"] == ["A", "B"]
