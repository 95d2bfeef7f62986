"""Helpers for the conformance suite: which server to run, test sequences, one session per process, geometry.

Environment:
  ROTRACK_BIN         the rotrack binary (default: target/release/rotrack, else target/debug/rotrack)
  ROTRACK_SERVER_CMD  the TraX server command line, shlex-split (default: "<ROTRACK_BIN> serve"); extra
                      arguments such as `--trax-version 3` are appended to it
"""
import json
import math
import os
import shlex
import shutil
import subprocess
import sys
import tempfile

import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(os.path.dirname(HERE))
sys.path.insert(0, os.path.join(REPO, "scripts"))

import vot_dataset  # noqa: E402  (scripts/vot_dataset.py)


def rotrack_bin():
    if os.environ.get("ROTRACK_BIN"):
        return os.environ["ROTRACK_BIN"]
    for profile in ("release", "debug"):
        path = os.path.join(REPO, "target", profile, "rotrack")
        if os.path.exists(path):
            return path
    pytest.fail("no rotrack binary: run `cargo build --release` or set ROTRACK_BIN")


def server_cmd(*extra):
    if os.environ.get("ROTRACK_SERVER_CMD"):
        return shlex.split(os.environ["ROTRACK_SERVER_CMD"]) + list(extra)
    return [rotrack_bin(), "serve"] + list(extra)


def run_session(steps=(), args=(), socket=False, env=None, timeout=60, raw_hello=False, cmd=None, fds=False):
    """Runs trax_driver.py on one scripted session in a fresh interpreter; returns its RESULT dict."""
    spec = {"cmd": cmd or server_cmd(*args), "steps": list(steps), "socket": socket, "env": env or {},
            "timeout": timeout, "raw_hello": raw_hello, "fds": fds}
    with tempfile.NamedTemporaryFile("w", suffix=".json", delete=False) as f:
        json.dump(spec, f)
    try:
        proc = subprocess.run([sys.executable, os.path.join(HERE, "trax_driver.py"), f.name],
                              capture_output=True, timeout=timeout + 45)
    finally:
        os.unlink(f.name)
    for line in proc.stdout.decode("utf-8", "replace").splitlines():
        if line.startswith("RESULT "):
            return json.loads(line[len("RESULT "):])
    pytest.fail("driver produced no result (rc=%s): %s" % (proc.returncode, proc.stderr.decode()[-2000:]))


class Sequence:
    """A VOT-layout sequence: frame paths and ground truth (lists of floats)."""

    def __init__(self, path):
        self.path = path
        with open(os.path.join(path, "groundtruth.txt")) as f:
            self.truth = [[float(v) for v in line.split(",")] for line in f if line.strip()]
        color = os.path.join(path, "color")
        self.frames = sorted(os.path.join(color, n) for n in os.listdir(color))
        assert len(self.frames) == len(self.truth), path

    def __len__(self):
        return len(self.frames)


def find_sequence_dir(root):
    """The directory under root (depth <= 2) that holds groundtruth.txt, or None."""
    for dirpath, dirs, files in os.walk(root):
        if "groundtruth.txt" in files and os.path.isdir(os.path.join(dirpath, "color")):
            return dirpath
        if dirpath.count(os.sep) - root.count(os.sep) >= 2:
            dirs[:] = []
    return None


def synth_rotating(out_dir):
    """Runs `rotrack synth OUT --kind rotating`; returns (sequence dir or None, process result)."""
    proc = subprocess.run([rotrack_bin(), "synth", out_dir, "--kind", "rotating"], capture_output=True, timeout=300)
    if proc.returncode != 0:
        return None, proc
    return find_sequence_dir(out_dir), proc


def poly(values):
    return {"poly": list(values)}


def rect(values):
    return {"rect": list(values)}


def bbox(values):
    """Axis-aligned x,y,w,h of a polygon (or a rectangle, unchanged)."""
    if len(values) == 4:
        return list(values)
    xs, ys = values[0::2], values[1::2]
    return [min(xs), min(ys), max(xs) - min(xs), max(ys) - min(ys)]


def points_of(reply):
    """Flat polygon coordinates of one reply object (rectangles as their 4 corners)."""
    if reply["type"] == "polygon":
        return [c for p in reply["points"] for c in p]
    x, y, w, h = reply["rect"]
    return [x, y, x + w, y, x + w, y + h, x, y + h]


def long_axis_angle(values):
    """Orientation (radians, modulo pi) of the longest side of a 4-point polygon."""
    pts = [(values[i], values[i + 1]) for i in range(0, 8, 2)]
    best = max(((pts[i], pts[(i + 1) % 4]) for i in range(4)),
               key=lambda e: (e[1][0] - e[0][0]) ** 2 + (e[1][1] - e[0][1]) ** 2)
    return math.atan2(best[1][1] - best[0][1], best[1][0] - best[0][0]) % math.pi


def angle_diff(a, b):
    """Smallest difference between two orientations modulo pi."""
    d = (a - b) % math.pi
    return min(d, math.pi - d)


def centre_of(values):
    xs, ys = values[0::2], values[1::2]
    if len(values) == 4:
        return values[0] + values[2] / 2.0, values[1] + values[3] / 2.0
    return sum(xs) / len(xs), sum(ys) / len(ys)


def vot_exe():
    exe = os.path.join(os.path.dirname(sys.executable), "vot")
    return exe if os.path.exists(exe) else shutil.which("vot")


def run_vot(args, env, cwd, timeout=900):
    proc = subprocess.run([vot_exe()] + args, cwd=cwd, env=env, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                          stderr=subprocess.STDOUT, timeout=timeout)
    return proc.returncode, proc.stdout.decode("utf-8", "replace")


def shared_dir():
    path = os.environ.get("ROTRACK_SHARED", os.path.join(REPO, "..", "shared"))
    return path if os.path.exists(os.path.join(path, "trax", "raw_trax_server.py")) else None


def reference_ini(path):
    """Writes a registry with the reference trackers of ../shared/trax/raw_trax_server.py (echo_raw: repeats
    the initial region; oracle_poly: returns the ground truth); returns False when ../shared is absent."""
    shared = shared_dir()
    if shared is None:
        return False
    server = os.path.abspath(os.path.join(shared, "trax", "raw_trax_server.py"))
    with open(path, "w") as f:
        f.write("[echo_raw]\nprotocol = trax\ncommand = \"%s\" \"%s\"\nenv_RAW_VER = 3\n\n"
                "[oracle_poly]\nprotocol = trax\ncommand = \"%s\" \"%s\"\nenv_RAW_VER = 3\nenv_RAW_MODE = oracle\n"
                % (sys.executable, server, sys.executable, server))
    return True
