"""pytest fixtures of the conformance suite: test sequences generated into temporary directories."""
import os
import sys

import pytest

from helpers import Sequence, synth_rotating, vot_dataset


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
    rot_b sequence written by scripts/vot_dataset.py (test_synth.py reports synth itself)."""
    out = str(tmp_path_factory.mktemp("synth"))
    seq_dir, proc = synth_rotating(out)
    if seq_dir is None:
        sys.stderr.write("note: `rotrack synth --kind rotating` unavailable (rc=%s), using rot_b\n" % proc.returncode)
        seq_dir = os.path.join(offline_sequences, "rot_b")
    return Sequence(seq_dir)
