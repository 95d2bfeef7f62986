"""Fixtures of the Python module's tests: the `rotrack` binary and synthetic sequences it writes."""
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def rotrack_bin():
    """The CLI (ROTRACK_BIN, else target/release/rotrack); tests that compare with it skip without it."""
    path = Path(os.environ.get("ROTRACK_BIN", REPO / "target" / "release" / "rotrack"))
    if not path.is_file():
        pytest.skip(f"needs the rotrack binary ({path}); build it or set ROTRACK_BIN")
    return path


def read_regions(path):
    """Result or ground-truth lines as lists of floats (a special code gives a 1-element list)."""
    return [[float(v) for v in line.split(",")] for line in Path(path).read_text().split()]


@pytest.fixture(scope="session")
def synth_seq(rotrack_bin, tmp_path_factory):
    """A 30-frame rotating synth sequence with PNG frames (lossless, so every reader sees the same pixels)."""
    out = tmp_path_factory.mktemp("synth") / "rot"
    subprocess.run([rotrack_bin, "synth", "--frames", "30", "--format", "png", out], check=True,
                   stdout=subprocess.DEVNULL)
    return out


def synth_frames(seq_dir):
    """The PNG frames of a synth sequence in order."""
    return sorted((Path(seq_dir) / "color").glob("*.png"))


@pytest.fixture(scope="session")
def ffmpeg():
    exe = shutil.which("ffmpeg")
    if exe is None:
        pytest.skip("needs ffmpeg (Debian: apt-get install ffmpeg)")
    return exe


def noise_frame(h=120, w=160, seed=0):
    """A textured RGB frame with a bright square at (60, 40)-(90, 70)."""
    rng = np.random.default_rng(seed)
    img = rng.integers(0, 120, (h, w, 3), dtype=np.uint8)
    img[40:70, 60:90] = rng.integers(150, 255, (30, 30, 3), dtype=np.uint8)
    return img
