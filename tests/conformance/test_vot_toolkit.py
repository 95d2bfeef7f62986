"""The VOT toolkit (vot-toolkit 0.9.0) running rotrack through the repository's tracker.ini.

`rotrack` is found on PATH, as after `cargo install --path .`: a temporary bin directory holding a link
to the built binary is put first on PATH. `vot` exits 0 even when the tracker failed, so every check
reads the log text and the result files (trax-and-vot.md §2.4-2.5).

Accuracy bound of the unsupervised experiment on the offline workspace (scripts/vot_dataset.py, 2 x 30
frames): an echo tracker that repeats the initial region scores 0.0915 and the ground truth 1.0 on this
data (test_reference_trackers_calibrate_the_workspace checks both when ../shared is present).
The default preset (siamfc-dsr + colour model) measured 0.897 on 2026-12-13 (siamfc-dsr 0.900, the earlier cfnet-dsr default 0.798); ROTRACK_MIN_ACCURACY (default 0.5, a
wide margin below that and far above the echo score) is the bound it must exceed.
"""
import configparser
import json
import os
import re
import subprocess
import sys

import pytest

from helpers import REPO, reference_ini, rotrack_bin, run_vot, synth_rotating, vot_dataset

TRACKER_INI = os.path.join(REPO, "tracker.ini")
IDENT = re.compile(r"^[a-zA-Z0-9-_]+$")
# Keys the 0.9.0 registry accepts for a trax tracker; anything else breaks `vot` (trax-and-vot.md §2.2).
ALLOWED_KEYS = {"label", "protocol", "command", "timeout", "version", "tags", "storage", "socket", "restart",
                "linkpaths"}
ALLOWED_PREFIXES = ("env_", "arg_", "meta_")
MIN_ACCURACY = float(os.environ.get("ROTRACK_MIN_ACCURACY", "0.5"))
SUCCESS_TEST = "Test concluded successfuly"  # sic, the toolkit's spelling
SUCCESS_EVAL = "Evaluation concluded successfuly"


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
        command = entry.get("command", "")
        assert re.fullmatch(r"rotrack serve --preset [a-z0-9-]+( --set [a-z_.]+=[a-z0-9_.]+)*", command), command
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


def test_reference_trackers_calibrate_the_workspace(vot_env, tmp_path):
    """The echo and oracle servers of ../shared/trax score 0.0915 and 1.0 here, as documented."""
    ref_ini = tmp_path / "reference.ini"
    if not reference_ini(str(ref_ini)):
        pytest.skip("../shared/trax/raw_trax_server.py not found (set ROTRACK_SHARED): no reference trackers")
    ws = tmp_path / "ws"
    vot_dataset.write_workspace(str(ws), [str(ref_ini)], ["unsupervised"])
    acc = evaluate(ws, ["echo_raw", "oracle_poly"], vot_env, "reference")
    assert abs(acc["echo_raw"] - 0.0915) < 0.002, acc
    assert acc["oracle_poly"] > 0.999, acc


@pytest.fixture(scope="module")
def rotrack_workspace(vot_env, tmp_path_factory):
    """A workspace where `vot evaluate` ran rotrack (unsupervised) and `vot analysis` scored it."""
    ws = tmp_path_factory.mktemp("rotrack-ws") / "ws"
    vot_dataset.write_workspace(str(ws), [TRACKER_INI], ["unsupervised"])
    acc = evaluate(ws, ["rotrack"], vot_env, "rotrack")
    return ws, acc


def test_vot_evaluate_and_analysis_accuracy(rotrack_workspace):
    _, acc = rotrack_workspace
    print("unsupervised accuracy:", acc)
    assert acc["rotrack"] > MIN_ACCURACY, "accuracy %.4f <= bound %.2f (echo 0.0915, oracle 1.0)" % (
        acc["rotrack"], MIN_ACCURACY)


def test_rotrack_eval_scores_the_toolkit_results(rotrack_workspace, tmp_path):
    """`rotrack eval` reads the toolkit's own result files (binary trajectories in 0.9.0) and its mean IoU
    equals the accuracy `vot analysis` reports (burnin 1: the initialisation frame alone is left out)."""
    ws, acc = rotrack_workspace
    results = os.path.join(ws, "results", "rotrack", "unsupervised")
    for seq in ("box_a", "rot_b"):
        files = set(os.listdir(os.path.join(results, seq)))
        assert seq + "_001.bin" in files and seq + "_001.txt" not in files, files
        assert seq + "_001_confidence.value" in files and seq + "_001_time.value" in files, files
    scores = tmp_path / "scores.json"
    proc = subprocess.run([rotrack_bin(), "eval", results, "--data", os.path.join(ws, "sequences"),
                           "--json", str(scores)], capture_output=True, timeout=300)
    out = proc.stdout.decode() + proc.stderr.decode()
    assert proc.returncode == 0, out
    with open(scores) as f:
        result = json.load(f)["results"][0]
    print("rotrack eval on the toolkit's results:", result["one_pass"]["mean_iou"], "vot analysis:", acc["rotrack"])
    assert result["sequences"] == 2, result
    assert abs(result["one_pass"]["mean_iou"] - acc["rotrack"]) < 1e-4, (result["one_pass"], acc)
    assert result["fps_total"] and result["fps_total"] > 0, "the _time.value files were not read: %r" % result


# ----------------------------------------------------------------------------------- rotrack synth


def test_rotrack_synth_sequence_loads_in_the_toolkit(tmp_path):
    """`rotrack synth --kind rotating` writes a sequence the toolkit reads: polygon ground truth, one per frame."""
    from vot.dataset import load_sequence
    from vot.region.shapes import Polygon

    seq_dir, proc = synth_rotating(str(tmp_path / "synth"))
    assert seq_dir is not None, "rotrack synth failed (rc=%s): %s" % (proc.returncode, proc.stderr.decode()[-2000:])
    seq = load_sequence(seq_dir)
    assert len(seq) >= 10 and "color" in seq.channels()
    width, height = seq.size
    assert width > 0 and height > 0
    truths = [seq.frame(i).groundtruth() for i in range(len(seq))]
    assert all(isinstance(t, Polygon) for t in truths), {type(t).__name__ for t in truths}
