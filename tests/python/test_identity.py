"""The Python module's tracks equal `rotrack track`'s result file on the same frames."""
import os
import subprocess
from pathlib import Path

import cv2
import pytest

import rotrack
from conftest import REPO, read_regions, synth_frames

def models_dir():
    """The NanoTrack v2 folder: ROTRACK_MODELS (or its nanotrackv2/) as for .ci/run, else the
    workplace's copy beside the repository."""
    env = os.environ.get("ROTRACK_MODELS")
    if not env:
        return REPO.parent / "shared" / "models" / "nanotrackv2"
    nested = Path(env) / "nanotrackv2"
    return nested if nested.is_dir() else Path(env)


MODELS = models_dir()


def result_line(est):
    """The line `rotrack track` writes for an estimate: its rectangle when unrotated, else its corners."""
    values = list(est.rect) if est.angle_deg == 0.0 else est.polygon.ravel().tolist()
    return ",".join(f"{0.0 if v == 0.0 else v:.4f}" for v in values)


def python_lines(seq_dir, preset, **params):
    frames = synth_frames(seq_dir)
    tracker = rotrack.Tracker(preset, **params)
    init = read_regions(seq_dir / "groundtruth.txt")[0]
    # OpenCV reads BGR: bgr=True gives the tracker the RGB frame the CLI decodes from the PNG.
    tracker.init(cv2.imread(str(frames[0]), cv2.IMREAD_COLOR), init, bgr=True)
    lines = ["1"]
    for path in frames[1:]:
        lines.append(result_line(tracker.update(cv2.imread(str(path), cv2.IMREAD_COLOR), bgr=True)))
    return lines


def cli_lines(rotrack_bin, seq_dir, out, preset, sets=()):
    cmd = [rotrack_bin, "track", seq_dir, "--preset", preset, "--out", out, "--force"]
    for kv in sets:
        cmd += ["--set", kv]
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    return (out / seq_dir.name / f"{seq_dir.name}_001.txt").read_text().split()


@pytest.mark.parametrize("preset", ["default", "cfnet-dsr", "siamfc-dsr"])
def test_tracks_equal_the_cli_results(rotrack_bin, synth_seq, tmp_path, preset):
    want = cli_lines(rotrack_bin, synth_seq, tmp_path, preset)
    got = python_lines(synth_seq, preset)
    assert len(want) == 30 and got == want


def test_learned_preset_equals_the_cli_results(rotrack_bin, synth_seq, tmp_path):
    if not (MODELS / "nanotrack_backbone_sim.onnx").is_file():
        pytest.skip(f"needs the NanoTrack v2 networks in {MODELS}")
    want = cli_lines(rotrack_bin, synth_seq, tmp_path, "nano-dsr", [f"{rotrack.MODEL_DIR_PARAM}={MODELS}"])
    assert python_lines(synth_seq, "nano-dsr", model_dir=MODELS) == want
