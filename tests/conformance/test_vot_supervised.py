"""Supervised (VOT2013-2019 baseline) experiment with vot-toolkit 0.7.4, the last version that runs it with
TraX trackers (trax-and-vot.md §2.6). Run with the 0.7.4 venv's interpreter (.ci/run's `vot-supervised`).

On the offline workspace (scripts/vot_dataset.py, box_a + rot_b, 30 frames each, re-initialisation 5
frames after a failure) the echo tracker scores accuracy 0.0022 with 2 failures per sequence (4 in all)
and the ground truth 1.0 with none; test_reference_trackers_calibrate_supervised checks that when
../shared is present. The default preset (siamfc-dsr + colour model) measured accuracy 0.893 with no failure (2026-12-13; siamfc-dsr 0.897, the earlier cfnet-dsr default 0.752); it must
keep accuracy above ROTRACK_MIN_SUP_ACCURACY (default 0.5) and fail at most ROTRACK_MAX_FAILURES
(default 1) times over both sequences.
"""
import json
import os

import pytest

from helpers import REPO, reference_ini, run_vot, vot_dataset

TRACKER_INI = os.path.join(REPO, "tracker.ini")
MIN_ACCURACY = float(os.environ.get("ROTRACK_MIN_SUP_ACCURACY", "0.5"))
MAX_FAILURES = float(os.environ.get("ROTRACK_MAX_FAILURES", "1"))


@pytest.fixture(scope="module", autouse=True)
def toolkit_074():
    import vot

    if not vot.__version__.startswith("0.7."):
        pytest.fail("this module needs vot-toolkit 0.7.x, found %s (run it with the 0.7.4 venv)" % vot.__version__)


def supervised(ws, trackers, env, name):
    """Runs the baseline experiment and its analysis; returns {tracker: (accuracy, cumulative failures)}."""
    rc, out = run_vot(["evaluate", "--workspace", str(ws)] + trackers, env, ws, timeout=1800)
    tail = out[-5000:]
    assert rc == 0 and "Evaluation concluded successfuly" in out, tail
    assert "encountered an error" not in out and "Error" not in out, tail
    rc, out = run_vot(["analysis", "--workspace", str(ws), "--name", name, "--format", "json"] + trackers, env, ws,
                      timeout=1800)
    path = os.path.join(ws, "analysis", name + ".json")
    assert rc == 0 and os.path.exists(path), out[-4000:]
    with open(path) as f:
        doc = json.load(f)
    # analyses in stack order: supervised_average_ar (accuracy, failures, ...), eao, cumulative_failures
    results = doc["results"]["baseline"]["results"]
    return {t: (results[0][j][0], results[2][j][0]) for j, t in enumerate(doc["trackers"].keys())}


def test_reference_trackers_calibrate_supervised(vot_env, tmp_path):
    ref = tmp_path / "reference.ini"
    if not reference_ini(str(ref)):
        pytest.skip("../shared/trax/raw_trax_server.py not found (set ROTRACK_SHARED): no reference trackers")
    ws = tmp_path / "ws"
    vot_dataset.write_workspace(str(ws), [str(ref)], ["baseline"])
    res = supervised(ws, ["echo_raw", "oracle_poly"], vot_env, "reference")
    assert abs(res["echo_raw"][0] - 0.0022) < 0.001 and res["echo_raw"][1] == 4, res
    assert res["oracle_poly"][0] > 0.999 and res["oracle_poly"][1] == 0, res


def test_supervised_accuracy_and_failures(vot_env, tmp_path):
    ws = tmp_path / "ws"
    vot_dataset.write_workspace(str(ws), [TRACKER_INI], ["baseline"])
    res = supervised(ws, ["rotrack"], vot_env, "rotrack")
    accuracy, failures = res["rotrack"]
    print("supervised accuracy %.4f, failures %s" % (accuracy, failures))
    assert accuracy > MIN_ACCURACY and failures <= MAX_FAILURES, (
        "accuracy %.4f (bound %.2f), failures %s (bound %s); echo 0.0022/4, oracle 1.0/0"
        % (accuracy, MIN_ACCURACY, failures, MAX_FAILURES))
