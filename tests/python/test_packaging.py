"""The installed distribution: an abi3 wheel, its licence files and metadata, and an ``hd2``
command on the PATH that is the cargo binary's CLI (same output, same exit codes)."""

import importlib.metadata as md
import os
import shutil
import subprocess
import sys

import hd2

HD2_BIN = os.environ.get("HD2_BIN") or os.path.join(
    os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))), "target", "release", "hd2"
)


def test_wheel_is_abi3_with_licences_and_metadata():
    dist = md.distribution("hd2")
    wheel = dist.read_text("WHEEL")
    assert wheel is not None and "-abi3-" in wheel, wheel
    files = {str(f) for f in dist.files or []}
    assert any(f.endswith("licenses/LICENSE-MIT") for f in files), files
    assert any(f.endswith("licenses/LICENSE-APACHE") for f in files)
    meta = dist.metadata
    assert meta["License-Expression"] == "MIT OR Apache-2.0"
    classifiers = meta.get_all("Classifier") or []
    assert "Typing :: Typed" in classifiers and any("3.11" in c for c in classifiers)
    assert "hd2" in (meta["Description"] or dist.read_text("METADATA") or "")
    assert hd2._hd2.__file__.endswith(".abi3.so")


def test_pip_installs_the_same_cli():
    eps = [e for e in md.entry_points(group="console_scripts") if e.name == "hd2"]
    assert eps and eps[0].value == "hd2.cli:main"
    script = os.path.join(os.path.dirname(sys.executable), "hd2")
    assert os.path.exists(script), script
    pip_cli = subprocess.run([script, "info", "--json"], capture_output=True, text=True, timeout=120)
    cargo_cli = subprocess.run([HD2_BIN, "info", "--json"], capture_output=True, text=True, timeout=120)
    assert pip_cli.returncode == cargo_cli.returncode == 0, pip_cli.stderr
    assert pip_cli.stdout == cargo_cli.stdout
    bad = subprocess.run([script, "track", "--dt", "0"], capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "--dt" in bad.stderr  # a bad argument value: 2 (issue 14)
    usage = subprocess.run([script, "no-such-command"], capture_output=True, text=True, timeout=120)
    assert usage.returncode == 2
    # A bare `hd2` is a usage error too: the help on stderr, exit 2 (issue 24).
    bare = subprocess.run([script], capture_output=True, text=True, timeout=120)
    assert bare.returncode == 2 and bare.stdout == "" and "Usage" in bare.stderr
    # `python -m hd2` is the same command (issue 24).
    mod = subprocess.run([sys.executable, "-m", "hd2", "info", "--json"], capture_output=True, text=True,
                         timeout=120)
    assert mod.returncode == 0 and mod.stdout == cargo_cli.stdout, mod.stderr
    assert shutil.which("hd2", path=os.path.dirname(sys.executable)) == script


def test_the_sdist_builds_with_locked(tmp_path):
    """Issue 24 item 6: the sdist holds the workspace and Cargo.lock as they are (maturin's
    git generator), so `cargo --locked` accepts it: resolving the unpacked sdist's workspace
    needs no change to its lock (what made `pip wheel` of the old sdist fail with --locked).
    The sources are the tree's own, which the test command builds already; compiling them a
    second time from the sdist (~5 min on 2 cores) is left out."""
    import tarfile

    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    maturin = shutil.which("maturin", path=os.path.dirname(sys.executable)) or "maturin"
    r = subprocess.run([maturin, "sdist", "-o", str(tmp_path)], cwd=root, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    (sdist,) = list(tmp_path.glob("hd2-*.tar.gz"))
    with tarfile.open(sdist) as t:
        names = t.getnames()
        t.extractall(tmp_path / "x", filter="data")
    top = tmp_path / "x" / names[0].split("/")[0]
    assert (top / "Cargo.lock").is_file() and (top / "crates" / "hd2-c" / "Cargo.toml").is_file()
    r = subprocess.run(["cargo", "metadata", "--locked", "--offline", "--format-version", "1"],
                       cwd=top, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    members = {p["name"] for p in __import__("json").loads(r.stdout)["packages"] if p["source"] is None}
    assert {"hd2", "hd2-core", "hd2-io", "hd2-py", "hd2-cli", "hd2-c"} <= members


def test_stubtest_passes_without_dask(tmp_path):
    """Issue 24 item 6: the stubs match the runtime when dask is not installed too (the test
    command's own stubtest runs with it): dask and distributed are made unimportable here."""
    for name in ("dask", "distributed"):
        (tmp_path / name).mkdir()
        (tmp_path / name / "__init__.py").write_text('raise ImportError("blocked for the test")\n')
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    env = dict(os.environ, PYTHONPATH=str(tmp_path))
    check = subprocess.run([sys.executable, "-c", "import dask"], capture_output=True, env=env)
    assert check.returncode != 0, "dask is blocked"
    r = subprocess.run([sys.executable, "-m", "mypy.stubtest", "hd2"], cwd=run_dir, capture_output=True,
                       text=True, env=env, timeout=600)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-2000:]
