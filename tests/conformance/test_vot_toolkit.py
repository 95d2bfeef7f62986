"""The VOT toolkit (vot-toolkit 0.9.0) running rotrack through the repository's tracker.ini.

`rotrack` is found on PATH, as after `cargo install --path .`: a temporary bin directory holding a link
to the built binary is put first on PATH. `vot` exits 0 even when the tracker failed, so every check
reads the log text and the result files (trax-and-vot.md §2.4-2.5).

Accuracy bound of the unsupervised experiment on the offline workspace (scripts/vot_dataset.py, 2 x 30
frames): an echo tracker that repeats the initial region scores 0.0915 and the ground truth 1.0 on this
data (test_reference_trackers_calibrate_the_workspace checks both when ../shared is present).
ROTRACK_MIN_ACCURACY (default below) is the bound the default preset must exceed.
"""
import configparser
import json
import os
import re
import shutil
import subprocess
import sys

import pytest

from helpers import REPO, rotrack_bin, vot_dataset

TRACKER_INI = os.path.join(REPO, "tracker.ini")
IDENT = re.compile(r"^[a-zA-Z0-9-_]+$")
# Keys the 0.9.0 registry accepts for a trax tracker; anything else breaks `vot` (trax-and-vot.md §2.2).
ALLOWED_KEYS = {"label", "protocol", "command", "timeout", "version", "tags", "storage", "socket", "restart",
                "linkpaths"}
ALLOWED_PREFIXES = ("env_", "arg_", "meta_")
MIN_ACCURACY = float(os.environ.get("ROTRACK_MIN_ACCURACY", "0.5"))
SUCCESS_TEST = "Test concluded successfuly"  # sic, the toolkit's spelling
SUCCESS_EVAL = "Evaluation concluded successfuly"


def vot_exe():
    exe = os.path.join(os.path.dirname(sys.executable), "vot")
    return exe if os.path.exists(exe) else shutil.which("vot")


@pytest.fixture(scope="module")
def vot_env(tmp_path_factory):
    """Environment for `vot`: rotrack first on PATH, a private TMPDIR (fresh dummy sequences)."""
    if vot_exe() is None:
        pytest.fail("the `vot` command (vot-toolkit 0.9.0) is not installed")
    bindir = tmp_path_factory.mktemp("bin")
    os.symlink(os.path.abspath(rotrack_bin()), bindir / "rotrack")
    tmp = tmp_path_factory.mktemp("vottmp")
    env = dict(os.environ)
    env["PATH"] = "%s%s%s" % (bindir, os.pathsep, env.get("PATH", ""))
    env["TMPDIR"] = str(tmp)
    env.pop("ROTRACK_SERVER_CMD", None)
    # Every vot command first asks GitHub for a newer version (5 s timeout, errors ignored): send that
    # request to a closed local port instead, so the checks never reach outside the machine.
    for var in ("HTTPS_PROXY", "https_proxy", "HTTP_PROXY", "http_proxy"):
        env[var] = "http://127.0.0.1:9"
    env["NO_PROXY"] = env["no_proxy"] = "127.0.0.1,localhost"
    return env


def run_vot(args, env, cwd, timeout=900):
    proc = subprocess.run([vot_exe()] + args, cwd=cwd, env=env, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                          stderr=subprocess.STDOUT, timeout=timeout)
    return proc.returncode, proc.stdout.decode("utf-8", "replace")


def assert_test_passed(rc, out):
    tail = out[-4000:]
    assert rc == 0, "vot exited %d\n%s" % (rc, tail)
    assert SUCCESS_TEST in out, tail
    assert "Error" not in out, tail
    assert "panicked at" not in out, tail


def tracker_announces_multiobject(out):
    return '"trax.multiobject=1"' in out


# ------------------------------------------------------------------------------------------ tracker.ini


def test_tracker_ini_entries_are_valid():
    text = open(TRACKER_INI).read()
    assert not re.search(r"%(?![%(])", text), "bare % in tracker.ini breaks configparser for every entry"
    ini = configparser.ConfigParser()
    ini.read_string(text)
    assert "rotrack" in ini.sections()
    for name in ini.sections():
        entry = ini[name]
        assert IDENT.match(name), name
        assert entry.get("protocol") == "trax", name
        assert re.fullmatch(r"rotrack serve --preset [a-z0-9-]+", entry.get("command", "")), entry.get("command")
        assert entry.get("timeout") == "30", name
        for key in entry:
            assert key in ALLOWED_KEYS or key.startswith(ALLOWED_PREFIXES), "%s: unknown key %s" % (name, key)
    assert ini["rotrack"]["command"] == "rotrack serve --preset default"


def test_toolkit_registry_loads_every_entry():
    from vot.tracker import Registry

    names = configparser.ConfigParser()
    names.read(TRACKER_INI)
    registry = Registry([TRACKER_INI])
    for name in names.sections():
        tracker = registry[name]
        assert tracker.protocol == "trax", name


# --------------------------------------------------------------------------------------------- vot test


def test_vot_test_on_the_dummy_sequence(vot_env, tmp_path):
    rc, out = run_vot(["--registry", TRACKER_INI, "test", "rotrack"], vot_env, tmp_path)
    assert_test_passed(rc, out)
    n_states = out.count("@@TRAX:state ")
    objects = 3 if tracker_announces_multiobject(out) else 1
    assert n_states == 50 * objects, "%d states for %d object(s) x 50 frames" % (n_states, objects)


def test_vot_test_on_a_rotating_polygon_sequence(vot_env, tmp_path, rot_seq):
    rc, out = run_vot(["--registry", TRACKER_INI, "test", "rotrack", "--sequence", rot_seq.path], vot_env, tmp_path)
    assert_test_passed(rc, out)
    # The polygon ground truth reaches the tracker as a polygon (8 numbers), not as its bounding box.
    init = re.search(r'@@TRAX:initialize "([^"]+)"', out)
    assert init and len(init.group(1).split(",")) == 8, init and init.group(0)
    assert out.count("@@TRAX:state ") == len(rot_seq)


# ------------------------------------------------------------------------------ evaluate on a workspace


def accuracy_by_tracker(analysis_json, experiment="unsupervised"):
    with open(analysis_json) as f:
        doc = json.load(f)
    trackers = list(doc["trackers"].keys())
    results = doc["results"][experiment]["results"]
    return {name: results[0][j][0] for j, name in enumerate(trackers)}


def evaluate(ws, trackers, env, name):
    rc, out = run_vot(["evaluate", "--workspace", str(ws), "--experiments", "unsupervised"] + trackers, env, ws,
                      timeout=1800)
    tail = out[-5000:]
    assert rc == 0, "vot evaluate exited %d\n%s" % (rc, tail)
    assert "encountered an error" not in out and "Error" not in out, tail
    assert SUCCESS_EVAL in out, tail
    for tracker in trackers:
        for seq in ("box_a", "rot_b"):
            folder = os.path.join(ws, "results", tracker, "unsupervised", seq)
            assert os.path.isdir(folder) and any(f.startswith(seq + "_001") for f in os.listdir(folder)), folder
    rc, out = run_vot(["analysis", "--workspace", str(ws), "--experiments", "unsupervised", "--name", name,
                       "--format", "json"] + trackers, env, ws, timeout=1800)
    path = os.path.join(ws, "analysis", name + ".json")
    assert rc == 0 and os.path.exists(path), out[-4000:]
    return accuracy_by_tracker(path)


def shared_dir():
    path = os.environ.get("ROTRACK_SHARED", os.path.join(REPO, "..", "shared"))
    return path if os.path.exists(os.path.join(path, "trax", "raw_trax_server.py")) else None


def test_reference_trackers_calibrate_the_workspace(vot_env, tmp_path):
    """The echo and oracle servers of ../shared/trax score 0.0915 and 1.0 here, as documented."""
    shared = shared_dir()
    if shared is None:
        pytest.skip("../shared/trax/raw_trax_server.py not found (set ROTRACK_SHARED): no reference trackers")
    server = os.path.abspath(os.path.join(shared, "trax", "raw_trax_server.py"))
    ref_ini = tmp_path / "reference.ini"
    ref_ini.write_text("[echo_raw]\nprotocol = trax\ncommand = \"%s\" \"%s\"\nenv_RAW_VER = 3\n\n"
                       "[oracle_poly]\nprotocol = trax\ncommand = \"%s\" \"%s\"\nenv_RAW_VER = 3\nenv_RAW_MODE = oracle\n"
                       % (sys.executable, server, sys.executable, server))
    ws = tmp_path / "ws"
    vot_dataset.write_workspace(str(ws), [str(ref_ini)])
    acc = evaluate(ws, ["echo_raw", "oracle_poly"], vot_env, "reference")
    assert abs(acc["echo_raw"] - 0.0915) < 0.002, acc
    assert acc["oracle_poly"] > 0.999, acc


def test_vot_evaluate_and_analysis_accuracy(vot_env, tmp_path):
    ws = tmp_path / "ws"
    vot_dataset.write_workspace(str(ws), [TRACKER_INI])
    acc = evaluate(ws, ["rotrack"], vot_env, "rotrack")
    print("unsupervised accuracy:", acc)
    assert acc["rotrack"] > MIN_ACCURACY, "accuracy %.4f <= bound %.2f (echo 0.0915, oracle 1.0)" % (
        acc["rotrack"], MIN_ACCURACY)
