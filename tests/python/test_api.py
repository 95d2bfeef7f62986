"""The Python API on synthetic NumPy frames: construction, regions, frame layouts, errors."""
import subprocess
import threading

import numpy as np
import pytest

import rotrack
from conftest import noise_frame


def track(tracker, frames, region, **kw):
    tracker.init(frames[0], region, **kw)
    return [tracker.update(f, **kw) for f in frames[1:]]


def moving_frames(n=6):
    base = noise_frame()
    return [np.ascontiguousarray(np.roll(base, (k, 2 * k), axis=(0, 1))) for k in range(n)]


def same(a, b):
    return [(e.center, e.size, e.angle_deg, e.confidence, e.lost) for e in a] == \
        [(e.center, e.size, e.angle_deg, e.confidence, e.lost) for e in b]


def test_presets_list_every_preset_with_defaults():
    table = rotrack.presets()
    assert {"default", "cfnet-dsr", "siamfc", "nano-dsr"} <= set(table)
    assert table["cfnet-dsr"]["rotation.step_deg"] > 0
    assert rotrack.MODEL_DIR_PARAM in table["nano"]


def test_bad_names_are_refused_with_the_cli_message(rotrack_bin, tmp_path):
    with pytest.raises(ValueError) as err:
        rotrack.Tracker("no-such-preset")
    cli = subprocess.run([rotrack_bin, "track", tmp_path, "--preset", "no-such-preset"],
                         capture_output=True, text=True)
    assert cli.returncode != 0 and str(err.value) in cli.stderr
    with pytest.raises(ValueError, match="unknown parameter 'rotation.nope'"):
        rotrack.Tracker(**{"rotation.nope": 1})
    with pytest.raises(ValueError, match="bad value"):
        rotrack.Tracker("cfnet-dsr", **{"rotation.step_deg": "fast"})


def test_dotted_parameters_change_the_tracker():
    frames = moving_frames()
    a = track(rotrack.Tracker("cfnet-dsr"), frames, (60, 40, 30, 30))
    b = track(rotrack.Tracker("cfnet-dsr", **{"rotation.step_deg": 5, "filter.learning_rate": 0.9}),
              frames, (60, 40, 30, 30))
    c = track(rotrack.Tracker("cfnet-dsr"), frames, (60, 40, 30, 30))
    assert same(a, c) and not same(a, b)


def test_estimate_follows_a_moving_square():
    est = track(rotrack.Tracker(), moving_frames(), (60, 40, 30, 30))[-1]
    x, y, w, h = est.rect
    assert abs(x - 70) < 2 and abs(y - 45) < 2 and abs(w - 30) < 3 and abs(h - 30) < 3
    assert est.polygon.shape == (4, 2) and est.polygon.dtype == np.float64
    assert est.center == pytest.approx((x + (w - 1) / 2, y + (h - 1) / 2), abs=1e-6)
    assert isinstance(est.lost, bool) and np.isfinite(est.confidence)
    assert "Estimate(center=" in repr(est)


def test_region_forms_agree():
    frames = moving_frames()
    rect = track(rotrack.Tracker(), frames, (60, 40, 30, 30))
    corners = [(60, 40), (89, 40), (89, 69), (60, 69)]
    assert same(rect, track(rotrack.Tracker(), frames, corners))
    assert same(rect, track(rotrack.Tracker(), frames, np.array(corners, dtype=float)))
    assert same(rect, track(rotrack.Tracker(), frames, [v for p in corners for v in p]))


def test_bgr_and_strided_views_equal_rgb():
    frames = moving_frames()
    rgb = track(rotrack.Tracker(), frames, (60, 40, 30, 30))
    bgr_copies = [np.ascontiguousarray(f[:, :, ::-1]) for f in frames]
    assert same(rgb, track(rotrack.Tracker(), bgr_copies, (60, 40, 30, 30), bgr=True))
    # A reversed view (negative strides, no copy) reads the same pixels.
    views = [f[:, :, ::-1][:, :, ::-1] for f in frames]
    assert same(rgb, track(rotrack.Tracker(), views, (60, 40, 30, 30)))
    rgba = [np.dstack([f, np.full(f.shape[:2], 7, np.uint8)]) for f in frames]
    assert same(rgb, track(rotrack.Tracker(), rgba, (60, 40, 30, 30)))


def test_grey_frames_track():
    grey = [f.mean(axis=2).astype(np.uint8) for f in moving_frames()]
    est = track(rotrack.Tracker(), grey, (60, 40, 30, 30))[-1]
    assert abs(est.rect[0] - 70) < 3


def test_bad_input_raises():
    t = rotrack.Tracker()
    frame = noise_frame()
    with pytest.raises(RuntimeError, match="init"):
        t.update(frame)
    with pytest.raises(TypeError, match="uint8"):
        t.init(frame.astype(np.float32), (60, 40, 30, 30))
    with pytest.raises(ValueError, match="H×W×3"):
        t.init(np.zeros((4, 4, 2), np.uint8), (1, 1, 2, 2))
    with pytest.raises(ValueError, match="region"):
        t.init(frame, (60, 40, 30))
    with pytest.raises(ValueError):
        t.init(frame, (60, 40, 0, 30))
    with pytest.raises(ValueError):
        t.init(frame, (60, 40, float("nan"), 30))


def test_learned_preset_without_networks_is_a_clear_error(tmp_path):
    with pytest.raises((RuntimeError, ValueError)) as err:
        rotrack.Tracker("nano", model_dir=tmp_path).init(noise_frame(), (60, 40, 30, 30))
    assert str(tmp_path) in str(err.value) or "onnx" in str(err.value).lower()


def test_trackers_in_threads_match_sequential_runs():
    frames = moving_frames(8)
    want = track(rotrack.Tracker("cfnet-dsr"), frames, (60, 40, 30, 30))
    got = [None] * 4

    def work(k):
        got[k] = track(rotrack.Tracker("cfnet-dsr"), frames, (60, 40, 30, 30))

    threads = [threading.Thread(target=work, args=(k,)) for k in range(4)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    assert all(same(want, g) for g in got)
