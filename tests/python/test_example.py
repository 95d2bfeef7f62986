"""The OpenCV-style example of docs/python.md runs as written on a clip made with FFmpeg."""
import re
import subprocess
import sys

from conftest import REPO, read_regions


def example_code():
    text = (REPO / "docs" / "python.md").read_text()
    return re.search(r"```python\n(.*?)```", text, re.S).group(1)


def test_docs_example_tracks_a_generated_mp4(ffmpeg, synth_seq, tmp_path):
    subprocess.run([ffmpeg, "-v", "error", "-framerate", "30", "-i", synth_seq / "color" / "%08d.png",
                    "-c:v", "libx264", "-pix_fmt", "yuv420p", tmp_path / "clip.mp4"], check=True)
    (tmp_path / "example.py").write_text(example_code())
    run = subprocess.run([sys.executable, "example.py"], cwd=tmp_path, capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    lines = run.stdout.splitlines()
    assert len(lines) == 29
    x, y, angle = (float(v) for v in re.findall(r"-?\d+\.\d+", lines[-1])[:3])
    truth = read_regions(synth_seq / "groundtruth.txt")[-1]
    cx, cy = sum(truth[0::2]) / 4, sum(truth[1::2]) / 4
    assert abs(x - cx) < 6 and abs(y - cy) < 6, (lines[-1], cx, cy)
