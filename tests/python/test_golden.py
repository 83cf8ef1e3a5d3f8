"""The Python results are the CLI's results: one typed model in the core, serialised once.

`dev.analyze(q).to_dict()` equals `hd2 analyze --json` key for key, and both equal the golden
record in tests/golden (taken before the typed-result refactor); `hd2.track` gives the golden
summary numbers of `hd2 track --compare`."""

import json
import math
import os
import subprocess
import tempfile

import hd2

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
GOLDEN = os.path.join(ROOT, "tests", "golden")
HD2 = os.environ.get("HD2_BIN") or os.path.join(ROOT, "target", "release", "hd2")


def _comparator():
    """The one golden comparator (crates/hd2-golden), the Rust golden test's own."""
    env = os.environ.get("HD2_GOLDEN_BIN")
    if env:
        return env
    for profile in ("release", "debug"):
        path = os.path.join(ROOT, "target", profile, "hd2-golden")
        if os.path.exists(path):
            return path
    raise AssertionError("hd2-golden is not built: cargo build -p hd2-golden (./scripts/test does)")


def _finite_or_null(v):
    """JSON as the CLI writes it: a non-finite float is null."""
    if isinstance(v, dict):
        return {k: _finite_or_null(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_finite_or_null(x) for x in v]
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def differences(case_file, got, want=None):
    """Fields of `got` (a JSON-able object, or the text of a CSV or text file) that differ from
    the golden `tests/golden/<case_file>` — or from `want`, an object or text of the same kind —
    under `tests/golden/policy.toml`; [] when there is none."""
    def dump(v):
        text = v if isinstance(v, str) else json.dumps(_finite_or_null(v), allow_nan=False)
        f = tempfile.NamedTemporaryFile("w", suffix=os.path.basename(case_file), delete=False, encoding="utf-8")
        with f:
            f.write(text)
        return f.name

    paths = [dump(got)] + ([] if want is None else [dump(want)])
    try:
        r = subprocess.run([_comparator(), case_file, *paths], capture_output=True, text=True, timeout=60)
    finally:
        for q in paths:
            os.unlink(q)
    assert r.returncode in (0, 1), r.stderr
    return r.stdout.splitlines()


def golden(case, name):
    with open(os.path.join(GOLDEN, case, name)) as f:
        return json.load(f)


def test_analyze_to_dict_is_the_cli_json():
    dev = hd2.Device.hd2()
    want = golden("analyze", "stdout.json")
    q = [arm["q"] for arm in want["arms"]]
    got = dev.analyze(q).to_dict()
    assert differences("analyze/stdout.json", got) == []
    cli = subprocess.run([HD2, "analyze", "--joints", ";".join(",".join(repr(x) for x in qk) for qk in q), "--json"],
                         capture_output=True, text=True, timeout=120)
    assert cli.returncode == 0, cli.stderr
    assert differences("analyze/stdout.json", got, json.loads(cli.stdout)) == []


def test_track_summary_is_the_cli_summary():
    want = golden("track", "summary.json")
    for controller in ("admissible", "paper"):
        got = hd2.track(controller=controller).summary.to_dict()
        assert differences("track/summary.json", {controller: got}, {controller: want[controller]}) == []


def test_workspace_summary_is_the_cli_summary():
    """`dev.workspace` over the CLI's default box (±0.16 m at 0.04 m) gives `hd2 workspace`'s
    golden summary."""
    import numpy as np

    dev = hd2.Device.hd2()
    c = dev.handle_pose(0, dev.home[0])[:3, 3]
    ws = dev.workspace(c - 0.16, c + 0.16, 0.04)
    assert differences("workspace/summary.json", ws.summary.to_dict()) == []
    with open(os.path.join(GOLDEN, "workspace", "workspace.csv"), encoding="utf-8") as f:
        header = f.readline().strip()
    assert ws.table.shape == (729, len(header.split(",")))
    rows = "\n".join(",".join(repr(float(x)) for x in row) for row in np.asarray(ws.table))
    assert differences("workspace/workspace.csv", header + "\n" + rows + "\n") == []


def test_info_is_the_cli_info_json():
    cli = subprocess.run([HD2, "info", "--json"], capture_output=True, text=True, timeout=120)
    assert cli.returncode == 0, cli.stderr
    got = hd2.Device.hd2().info()
    assert differences("info_json/stdout.json", got, json.loads(cli.stdout)) == []
    assert differences("info_json/stdout.json", got) == []
    assert got["mobility"]["controlled"] == 5 and got["arms"] == ["A", "B"]


def test_the_comparator_passes_a_better_residual_and_fails_a_physical_change():
    """The policy at work from Python: a smaller closure residual is no difference, a link length
    off by a millionth of a metre is, and a floor is judged on the output alone."""
    want = golden("analyze", "stdout.json")
    better = json.loads(json.dumps(want))
    better["closure_residual"] = 1e-17
    assert differences("analyze/stdout.json", better) == []
    worse = json.loads(json.dumps(want))
    worse["closure_residual"] = 1e-9
    assert any("closure_residual" in d for d in differences("analyze/stdout.json", worse))
    moved = json.loads(json.dumps(want))
    moved["arms"][0]["tip_pose"][0][3] += 1e-6
    assert any("tip_pose[0][3]" in d for d in differences("analyze/stdout.json", moved))
