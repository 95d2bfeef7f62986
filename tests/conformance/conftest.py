"""pytest fixtures of the conformance suite: generated test sequences and the environment for `vot`."""
import os
import sys

import pytest

from helpers import Sequence, rotrack_bin, synth_rotating, vot_dataset, vot_exe


@pytest.fixture(scope="session")
def offline_sequences(tmp_path_factory):
    root = str(tmp_path_factory.mktemp("offline"))
    vot_dataset.write_sequences(root)
    return root


@pytest.fixture(scope="session")
def box_seq(offline_sequences):
    return Sequence(os.path.join(offline_sequences, "box_a"))


@pytest.fixture(scope="session")
def rot_seq(tmp_path_factory, offline_sequences):
    """A rotating-polygon sequence from `rotrack synth --kind rotating`; when synth is not available, the
    rot_b sequence written by scripts/vot_dataset.py (test_vot_toolkit.py checks synth itself)."""
    out = str(tmp_path_factory.mktemp("synth"))
    seq_dir, proc = synth_rotating(out)
    if seq_dir is None:
        sys.stderr.write("note: `rotrack synth --kind rotating` unavailable (rc=%s), using rot_b\n" % proc.returncode)
        seq_dir = os.path.join(offline_sequences, "rot_b")
    return Sequence(seq_dir)


@pytest.fixture(scope="session")
def vot_env(tmp_path_factory):
    """Environment for `vot`: rotrack first on PATH, a private TMPDIR (fresh dummy sequences)."""
    if vot_exe() is None:
        pytest.fail("no `vot` command (vot-toolkit) next to %s or on PATH" % sys.executable)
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
