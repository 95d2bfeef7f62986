"""`rotrack serve` driven by the reference TraX client (libtrax from vot-trax 4.0.2), one session per process.

Each module-scoped fixture runs one scripted session (helpers.run_session); several tests then check
different aspects of that session, so a failure names what broke without re-running the server.
"""
import configparser
import math
import os
import shlex
import shutil
import subprocess

import pytest

from helpers import (REPO, angle_diff, bbox, centre_of, long_axis_angle, points_of, poly, rect, rotrack_bin,
                     run_session, server_cmd)

# The toolkit's watchdog gives a tracker 3 s to exit after quit before SIGTERM (trax-and-vot.md §2.4).
EXIT_LIMIT_S = 3.0
FRAMES = 10


def assert_ok(res):
    """No client error, no panic, exit status 0 within EXIT_LIMIT_S."""
    assert "error" not in res, "session failed at step %s: %s\n--- output ---\n%s" % (
        res.get("error_step"), res.get("error"), res.get("output", "")[-3000:])
    assert "panicked at" not in res.get("output", ""), res["output"][-3000:]
    assert res["exit"] == 0, "exit status %r\n%s" % (res["exit"], res.get("output", "")[-3000:])
    assert res["exit_s"] <= EXIT_LIMIT_S, "exit took %.2f s" % res["exit_s"]


def track_steps(seq, init_region, n=FRAMES, start=0):
    steps = [{"op": "init", "image": seq.frames[start], "objects": [init_region]}]
    steps += [{"op": "frame", "image": seq.frames[i]} for i in range(start + 1, start + n)]
    return steps


def single(reply):
    assert len(reply) == 1, "expected one object per state, got %d" % len(reply)
    return reply[0]


def assert_polygon4(obj):
    assert obj["type"] == "polygon", "reply is %s, expected a polygon: %r" % (obj["type"], obj)
    assert len(obj["points"]) == 4, "polygon with %d points" % len(obj["points"])
    assert all(math.isfinite(c) for p in obj["points"] for c in p), obj


def assert_region(obj):
    """A usable state: a 4-point polygon or a rectangle (what each test of another aspect accepts)."""
    if obj["type"] == "rectangle":
        assert all(math.isfinite(v) for v in obj["rect"]), obj
    else:
        assert_polygon4(obj)


def confidence_of(obj):
    assert "confidence" in obj["props"], "state without confidence: %r" % obj["props"]
    value = float(obj["props"]["confidence"])  # raises (fails the test) when it does not parse
    assert math.isfinite(value), obj["props"]
    return value


def centre_error(obj, truth):
    (ax, ay), (bx, by) = centre_of(points_of(obj)), centre_of(truth)
    return math.hypot(ax - bx, ay - by)


# ---------------------------------------------------------------------------------------------- handshake


@pytest.fixture(scope="module")
def hello_session():
    return run_session(steps=[{"op": "quit"}])


def test_hello_is_the_first_output_line_and_eof_exits_0():
    res = run_session(raw_hello=True, timeout=30)
    first = res["first_line"]
    assert first.startswith("@@TRAX:hello "), "first output line: %r" % first
    assert first.endswith("\n") and not first.endswith("\r\n"), repr(first)
    assert res["exit"] == 0, "exit %r after stdin closed; output: %s" % (res["exit"], res["output"])
    assert res["exit_s"] <= EXIT_LIMIT_S


def test_handshake_fields(hello_session):
    res = hello_session
    assert_ok(res)
    hs = res["handshake"]
    assert hs["version"] == 4, hs
    assert hs["name"], "empty trax.name"
    assert "rectangle" in hs["regions"] and "polygon" in hs["regions"], hs["regions"]
    assert "path" in hs["images"], hs["images"]
    assert hs["channels"] == ["color"], hs["channels"]


# ------------------------------------------------------------------------------- rectangle initialisation


@pytest.fixture(scope="module")
def rect_session(box_seq):
    steps = track_steps(box_seq, rect(box_seq.truth[0])) + [{"op": "quit"}]
    return run_session(steps=steps)


def test_rect_init_session_completes_and_quit_exits_0(rect_session):
    assert_ok(rect_session)
    assert len(rect_session["replies"]) == FRAMES


def test_rect_init_replies_are_4_point_polygons(rect_session):
    """The reply is the rotated box as a polygon even for a rectangle initialization (algorithm.md §2 R)."""
    assert_ok(rect_session)
    for reply in rect_session["replies"]:
        assert_polygon4(single(reply))


def test_confidence_on_every_state(rect_session):
    assert_ok(rect_session)
    for reply in rect_session["replies"]:
        confidence_of(single(reply))


def test_rect_init_first_state_is_the_initial_box(rect_session, box_seq):
    assert_ok(rect_session)
    first = single(rect_session["replies"][0])
    assert_region(first)
    got = bbox(points_of(first))
    want = box_seq.truth[0]
    # VOT x,y,w,h spans pixels x..x+w-1: a polygon's bbox is w-1 wide, a rectangle's w.
    assert abs(got[0] - want[0]) <= 1.5 and abs(got[1] - want[1]) <= 1.5, (got, want)
    assert abs(got[2] - want[2]) <= 1.5 and abs(got[3] - want[3]) <= 1.5, (got, want)


def test_rect_init_follows_the_box(rect_session, box_seq):
    assert_ok(rect_session)
    last = single(rect_session["replies"][-1])
    err = centre_error(last, box_seq.truth[FRAMES - 1])
    assert err < 6.0, "centre error %.1f px after %d frames" % (err, FRAMES)


# --------------------------------------------------------------------------------- polygon initialisation


@pytest.fixture(scope="module")
def poly_session(rot_seq):
    steps = track_steps(rot_seq, poly(rot_seq.truth[0])) + [{"op": "quit"}]
    return run_session(steps=steps)


def test_polygon_init_replies_are_4_point_polygons(poly_session):
    assert_ok(poly_session)
    assert len(poly_session["replies"]) == FRAMES
    for reply in poly_session["replies"]:
        assert_polygon4(single(reply))
        confidence_of(single(reply))


def test_polygon_init_state_keeps_the_rotated_region(poly_session, rot_seq):
    assert_ok(poly_session)
    first = points_of(single(poly_session["replies"][0]))
    truth = rot_seq.truth[0]
    assert angle_diff(long_axis_angle(first), long_axis_angle(truth)) < math.radians(1.0), (first, truth)
    assert centre_error(single(poly_session["replies"][0]), truth) < 1.0, (first, truth)


def test_polygon_init_angle_follows_the_rotation(poly_session, rot_seq):
    assert_ok(poly_session)
    worst = 0.0
    for i, reply in enumerate(poly_session["replies"]):
        got = long_axis_angle(points_of(single(reply)))
        worst = max(worst, angle_diff(got, long_axis_angle(rot_seq.truth[i])))
    assert worst < math.radians(10.0), "worst angle error %.1f deg over %d frames" % (math.degrees(worst), FRAMES)
    err = centre_error(single(poly_session["replies"][-1]), rot_seq.truth[FRAMES - 1])
    assert err < 6.0, "centre error %.1f px after %d frames" % (err, FRAMES)


# ---------------------------------------------------------------------- reset and re-initialisation, v4/v3


def reinit_steps(seq, second=15):
    return (track_steps(seq, rect(seq.truth[0]), n=4)
            + track_steps(seq, rect(seq.truth[second]), n=4, start=second) + [{"op": "quit"}])


def check_reinit(res, seq, second=15):
    assert_ok(res)
    assert len(res["replies"]) == 8
    for reply in res["replies"]:
        assert_region(single(reply))
        confidence_of(single(reply))
    # The state answering the second initialization is that region, not the old track.
    got = bbox(points_of(single(res["replies"][4])))
    want = seq.truth[second]
    assert abs(got[0] - want[0]) <= 1.5 and abs(got[1] - want[1]) <= 1.5, (got, want)


def test_v4_reset_and_reinit_in_the_same_process(box_seq):
    res = run_session(steps=reinit_steps(box_seq))
    check_reinit(res, box_seq)
    assert res["handshake"]["version"] == 4
    # libtrax resets a v4 server with a bare initialize before the new object (the log holds both directions).
    assert "@@TRAX:initialize \n" in res["output"], res["output"][-3000:]
    assert res["output"].count("@@TRAX:hello") == 1, "server restarted?"


def test_v3_init_and_reinit_with_trax_version_3(box_seq):
    res = run_session(steps=reinit_steps(box_seq), args=["--trax-version", "3"])
    assert res.get("handshake", {}).get("version") == 3, res.get("handshake")
    check_reinit(res, box_seq)


# ------------------------------------------------------------------------------------ paths, socket, exit


def test_frame_path_with_spaces_and_quotes(box_seq, tmp_path):
    odd = tmp_path / "dir with spaces" / 'and "double" \'single\' quotes'
    odd.mkdir(parents=True)
    frames = []
    for i, src in enumerate(box_seq.frames[:5]):
        dst = odd / ('frame %d "q" \'s\'.jpg' % (i + 1))
        shutil.copy(src, dst)
        frames.append(str(dst))
    steps = [{"op": "init", "image": frames[0], "objects": [rect(box_seq.truth[0])]}]
    steps += [{"op": "frame", "image": f} for f in frames[1:]] + [{"op": "quit"}]
    res = run_session(steps=steps)
    assert_ok(res)
    assert len(res["replies"]) == 5
    for reply in res["replies"]:
        assert_region(single(reply))


def test_socket_mode(box_seq):
    res = run_session(steps=track_steps(box_seq, rect(box_seq.truth[0]), n=5) + [{"op": "quit"}], socket=True)
    assert_ok(res)
    assert len(res["replies"]) == 5
    for reply in res["replies"]:
        assert_region(single(reply))
        confidence_of(single(reply))
    # The toolkit never reads the tracker's stdout/stderr in socket mode: ~64 KiB blocks the tracker.
    assert res["output_bytes"] < 16 * 1024, "server printed %d bytes in socket mode" % res["output_bytes"]


@pytest.fixture(scope="module")
def fds_session(box_seq):
    """A whole session over two fresh pipes named in TRAX_IN / TRAX_OUT (libtrax's explicit-fd mode)."""
    return run_session(steps=track_steps(box_seq, rect(box_seq.truth[0])) + [{"op": "quit"}], fds=True)


def test_explicit_fds_whole_session(fds_session, box_seq):
    res = fds_session
    assert_ok(res)
    assert res["handshake"]["version"] == 4, res["handshake"]
    assert len(res["replies"]) == FRAMES
    for reply in res["replies"]:
        assert_polygon4(single(reply))
        confidence_of(single(reply))
    err = centre_error(single(res["replies"][-1]), box_seq.truth[FRAMES - 1])
    assert err < 6.0, "centre error %.1f px after %d frames" % (err, FRAMES)


def test_explicit_fds_leave_stdin_and_stdout_untouched(fds_session):
    """The decoy quit waiting on stdin is never read, nothing reaches stdout, both pipes stay blocking."""
    res = fds_session
    assert_ok(res)
    assert res["stdin_unread"] == len(b"@@TRAX:quit \n"), res
    assert res["stdout_bytes"] == 0, res
    assert res["stdin_blocking"] and res["stdout_blocking"], res


def test_truncated_jpeg_is_tracked_with_one_warning(box_seq, tmp_path):
    """A frame cut to a third of its bytes is decoded as far as it goes and tracked; the log (stderr,
    kept apart from the protocol by the explicit fds) has one warning naming the file."""
    frames = list(box_seq.frames[:5])
    with open(frames[2], "rb") as f:
        data = f.read()
    assert data[:2] == b"\xff\xd8", "the test sequence is expected to be JPEG"
    cut = tmp_path / "00000003.jpg"
    cut.write_bytes(data[:len(data) // 3])
    frames[2] = str(cut)
    steps = [{"op": "init", "image": frames[0], "objects": [rect(box_seq.truth[0])]}]
    steps += [{"op": "frame", "image": f} for f in frames[1:]] + [{"op": "quit"}]
    res = run_session(steps=steps, fds=True)
    assert_ok(res)
    assert len(res["replies"]) == 5
    for reply in res["replies"]:
        assert_region(single(reply))
    log = res["output"]
    assert log.count("premature end of data") == 1, log
    assert str(cut) in log, log


def serve_with_env(extra_env, pass_fds=()):
    env = dict(os.environ)
    env.update(extra_env)
    proc = subprocess.run(server_cmd(), env=env, pass_fds=pass_fds, stdin=subprocess.DEVNULL,
                          capture_output=True, timeout=30)
    return proc.returncode, proc.stdout.decode("utf-8", "replace"), proc.stderr.decode("utf-8", "replace")


@pytest.mark.parametrize("env,needle", [
    ({"TRAX_IN": "three"}, "TRAX_IN='three' is not a file descriptor number"),
    ({"TRAX_OUT": "-1"}, "TRAX_OUT='-1' is not a file descriptor number"),
    ({"TRAX_IN": "917"}, "TRAX_IN=917: file descriptor 917 is not open"),
])
def test_bad_explicit_fd_is_a_clear_error(env, needle):
    rc, out, err = serve_with_env(env)
    assert rc == 3, "exit %r: %s" % (rc, err)
    assert needle in err, err
    assert "@@TRAX:hello" not in out, "hello sent despite the bad descriptor: %r" % out
    assert "panicked at" not in err


def test_explicit_fd_open_the_wrong_way_is_a_clear_error():
    read_end, write_end = os.pipe()
    try:
        rc, out, err = serve_with_env({"TRAX_IN": str(write_end)}, pass_fds=(write_end,))
    finally:
        os.close(read_end)
        os.close(write_end)
    assert rc == 3, "exit %r: %s" % (rc, err)
    assert "TRAX_IN=%d: file descriptor %d is not open for reading" % (write_end, write_end) in err, err


def test_eof_after_tracking_exits_0(box_seq):
    res = run_session(steps=track_steps(box_seq, rect(box_seq.truth[0]), n=3) + [{"op": "eof"}])
    assert_ok(res)


# ----------------------------------------------------------------------------------------- bad input


def check_terminated(res, expect_step):
    assert "panicked at" not in res.get("output", ""), res["output"][-3000:]
    err = res.get("error", "")
    prefix = "TraxException: Server terminated the session: "
    assert err.startswith(prefix), "expected a quit with a reason, got %r\n%s" % (err, res.get("output", "")[-2000:])
    reason = err[len(prefix):].strip()
    assert len(reason) >= 10, "reason too short to be clear: %r" % reason
    assert res["error_step"] == expect_step, res
    assert res["exit"] not in (0, "timeout"), "exit status %r" % res["exit"]
    return reason


def test_missing_image_at_init_quits_with_reason(box_seq, tmp_path):
    missing = str(tmp_path / "no such frame.jpg")
    res = run_session(steps=[{"op": "init", "image": missing, "objects": [rect(box_seq.truth[0])]}])
    reason = check_terminated(res, 0)
    assert "no such frame.jpg" in reason or "No such file" in reason or "not found" in reason.lower(), reason


def test_corrupt_image_mid_sequence_quits_with_reason(box_seq, tmp_path):
    bad = tmp_path / "00000004.jpg"
    bad.write_bytes(b"\xff\xd8\xff\xe0 this is not really a jpeg" * 10)
    steps = track_steps(box_seq, rect(box_seq.truth[0]), n=3) + [{"op": "frame", "image": str(bad)}]
    check_terminated(run_session(steps=steps), 3)


def test_unknown_parameter_is_refused():
    res = run_session(raw_hello=True, args=["--set", "no_such.parameter=1"], timeout=30)
    text = res["first_line"] + res["output"]
    assert res["exit"] not in (0, "timeout"), "exit %r: %s" % (res["exit"], text)
    assert "no_such.parameter" in text, text
    assert "panicked at" not in text


# ------------------------------------------------------------------------------------------ multi-object


def three_boxes(seq, i):
    """Three boxes at distinct places in frame i: the box and two background patches."""
    x, y, w, h = seq.truth[i]
    return [rect([x, y, w, h]), rect([200.0, 150.0, 40.0, 30.0]), rect([250.0, 30.0, 30.0, 40.0])]


def test_multiobject_three_objects_and_one_added(hello_session, box_seq):
    if not hello_session.get("handshake", {}).get("multiobject"):
        pytest.skip("server does not announce trax.multiobject")
    steps = [{"op": "init", "image": box_seq.frames[0], "objects": three_boxes(box_seq, 0)}]
    steps += [{"op": "frame", "image": box_seq.frames[i]} for i in range(1, 5)]
    steps += [{"op": "frame", "image": box_seq.frames[5], "add": [rect([150.0, 20.0, 30.0, 30.0])]}]
    steps += [{"op": "frame", "image": box_seq.frames[i]} for i in range(6, 8)] + [{"op": "quit"}]
    res = run_session(steps=steps)
    assert_ok(res)
    counts = [len(r) for r in res["replies"]]
    assert counts == [3] * 5 + [4] * 3, counts
    for reply in res["replies"]:
        for obj in reply:
            assert_region(obj)
            confidence_of(obj)
    # Objects keep their initialization order: the static background patches stay where they were.
    first = res["replies"][0]
    for k, want in enumerate(three_boxes(box_seq, 0)):
        got = bbox(points_of(first[k]))
        assert abs(got[0] - want["rect"][0]) <= 1.5 and abs(got[1] - want["rect"][1]) <= 1.5, (k, got, want)
    added = bbox(points_of(res["replies"][5][3]))
    assert abs(added[0] - 150.0) <= 1.5 and abs(added[1] - 20.0) <= 1.5, added


# ------------------------------------------------------------------------------- presets in tracker.ini


def tracker_ini_entries():
    ini = configparser.ConfigParser()
    ini.read(os.path.join(REPO, "tracker.ini"))
    return [(name, ini[name]["command"]) for name in ini.sections()]


@pytest.mark.parametrize("name,command", tracker_ini_entries())
def test_tracker_ini_command_runs(name, command, box_seq):
    """Every registered preset starts and tracks (rotrack on PATH replaced by the built binary)."""
    argv = shlex.split(command)
    assert os.path.basename(argv[0]) == "rotrack", command
    env = {}
    preset = argv[argv.index("--preset") + 1] if "--preset" in argv[:-1] else ""
    if preset.startswith("nano"):
        models = os.environ.get("ROTRACK_MODELS") or os.path.join(
            os.environ.get("ROTRACK_SHARED", os.path.join(REPO, "..", "shared")), "models", "nanotrackv2")
        if not os.path.isdir(models):
            pytest.skip("%s: NanoTrack v2 network files not found (set ROTRACK_MODELS)" % name)
        env["ROTRACK_MODELS"] = models
    if os.environ.get("ROTRACK_SERVER_CMD"):
        cmd = server_cmd(*argv[2:])
    else:
        cmd = [rotrack_bin()] + argv[1:]
    res = run_session(steps=track_steps(box_seq, rect(box_seq.truth[0]), n=3) + [{"op": "quit"}], cmd=cmd, env=env)
    assert_ok(res)
    for reply in res["replies"]:
        assert_region(single(reply))
