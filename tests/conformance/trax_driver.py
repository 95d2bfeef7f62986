#!/usr/bin/env python3
"""Runs one scripted TraX session against a server through libtrax's C client (vot-trax 4.0.2).

Usage: trax_driver.py SPEC_JSON_FILE      (prints one line `RESULT <json>` and exits 0)

This runs in its own interpreter per case because the ctypes bindings can crash at teardown after an
error; the caller (conftest.run_session) only reads the RESULT line. SPEC keys:
  cmd       server argv (list)
  env       extra environment variables (dict)
  socket    true: listen on 127.0.0.1:<free port>, export TRAX_SOCKET, Client(stream=<listening fd>)
  fds       true: two fresh pipes passed to the server (pass_fds) and named in TRAX_IN / TRAX_OUT, as
            libtrax's explicit-fd mode does; the server's stdin is a pipe holding a decoy quit line and
            its stdout a pipe, both kept open here so their state can be checked afterwards
  timeout   seconds for the whole session; then the server is killed (the client sees EOF)
  steps     list of {"op": ...}:
              init   {"image": path, "objects": [region, ...], "props": {...}}   (Client.initialize)
              frame  {"image": path, "add": [region, ...]}                      (Client.frame)
              quit                                                              (Client.quit)
              eof    close our end of the server's stdin
            a region is {"rect": [x, y, w, h]} or {"poly": [x1, y1, ..., xn, yn]}
  raw_hello with no steps: read the server's first output line without libtrax, then close stdin
RESULT keys: handshake (name, regions, images, channels, multiobject, version, custom), replies (one list
per answered step: [{"type", "points" | "rect", "props"}]), error (TraxException text or other failure,
with the step index in error_step), exit (return code or "timeout"), exit_s (seconds from the last
step to exit), output (the server's stdout+stderr, or the client log in pipe mode), output_bytes; in fds
mode also stdin_unread (bytes of the decoy still in the stdin pipe), stdout_bytes (what reached stdout),
stdin_blocking / stdout_blocking (whether those pipes were left in blocking mode).
"""
import json
import os
import re
import socket
import subprocess
import sys
import tempfile
import threading
import time


# Objects of the bindings are kept alive until os._exit: their finalizers (trax_cleanup) can crash.
KEEP = []


class Watchdog:
    """Kills the server when the session runs too long: the client then sees EOF and returns."""

    def __init__(self, seconds):
        self.fired = False
        self.proc = None
        self.timer = threading.Timer(seconds, self._fire)
        self.timer.daemon = True
        self.timer.start()

    def _fire(self):
        self.fired = True
        if self.proc is not None and self.proc.poll() is None:
            self.proc.kill()

    def cancel(self):
        self.timer.cancel()


def region_of(spec, Rectangle, Polygon):
    if "rect" in spec:
        x, y, w, h = spec["rect"]
        return Rectangle.create(x, y, w, h)
    v = spec["poly"]
    return Polygon.create([(float(v[i]), float(v[i + 1])) for i in range(0, len(v), 2)])


def describe(region):
    kind = region.type
    out = {"type": kind}
    if kind == "polygon":
        out["points"] = [list(region.get(i)) for i in range(region.size())]
    elif kind == "rectangle":
        out["rect"] = list(region.bounds())
    elif kind == "special":
        out["code"] = region.code()
    return out


def wait_exit(p, limit):
    t0 = time.time()
    try:
        rc = p.wait(limit)
    except subprocess.TimeoutExpired:
        p.kill()
        p.wait()
        rc = "timeout"
    return rc, round(time.time() - t0, 3)


def raw_hello(spec, env, res, dog):
    p = subprocess.Popen(spec["cmd"], stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         env=env, bufsize=0)
    dog.proc = p
    first = p.stdout.readline()
    p.stdin.close()
    res["first_line"] = first.decode("utf-8", "replace")
    res["exit"], res["exit_s"] = wait_exit(p, 5)
    rest = p.stdout.read() + p.stderr.read()
    res["output"] = rest.decode("utf-8", "replace")[-4000:]


class ExplicitPipes:
    """The pipes of an explicit-fd session: the protocol pair (TRAX_IN / TRAX_OUT) and the server's stdio."""

    DECOY = b"@@TRAX:quit \n"

    def __init__(self, env):
        self.server_in, self.to_server = os.pipe()
        self.from_server, self.server_out = os.pipe()
        self.stdin_r, self.stdin_w = os.pipe()
        self.stdout_r, self.stdout_w = os.pipe()
        os.write(self.stdin_w, self.DECOY)
        env["TRAX_IN"] = str(self.server_in)
        env["TRAX_OUT"] = str(self.server_out)

    def passed(self):
        return (self.server_in, self.server_out)

    def started(self):
        """Closes the server's ends here (stdin_r stays open so the decoy can be read back)."""
        for fd in (self.server_in, self.server_out, self.stdout_w):
            os.close(fd)

    def inspect(self):
        out = {"stdin_blocking": os.get_blocking(self.stdin_r), "stdout_blocking": os.get_blocking(self.stdout_r)}
        os.set_blocking(self.stdin_r, False)
        try:
            out["stdin_unread"] = len(os.read(self.stdin_r, 4096))
        except BlockingIOError:
            out["stdin_unread"] = 0
        out["stdout_bytes"] = len(os.read(self.stdout_r, 65536))  # the server has exited: EOF follows the data
        return out


def session(spec, env, res, dog):
    from trax import TraxException
    from trax.client import Client
    from trax.image import FileImage
    from trax.region import Polygon, Rectangle

    log = []
    listener = None
    outfile = None
    fds = None
    if spec.get("fds"):
        fds = ExplicitPipes(env)
        outfile = tempfile.TemporaryFile()
        p = subprocess.Popen(spec["cmd"], stdin=fds.stdin_r, stdout=fds.stdout_w, stderr=outfile, env=env,
                             pass_fds=fds.passed(), bufsize=0)
        fds.started()
    elif spec.get("socket"):
        listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        listener.bind(("127.0.0.1", 0))
        listener.listen(1)
        env["TRAX_SOCKET"] = str(listener.getsockname()[1])
        # As in the toolkit, the server's stdio is not the protocol channel; keep what it prints.
        outfile = tempfile.TemporaryFile()
        p = subprocess.Popen(spec["cmd"], stdin=subprocess.PIPE, stdout=outfile, stderr=subprocess.STDOUT,
                             env=env, bufsize=0)
    else:
        p = subprocess.Popen(spec["cmd"], stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                             env=env, bufsize=0)
    dog.proc = p
    res["replies"] = []
    step_i = -1
    try:
        if fds is not None:
            client = Client(stream=(fds.to_server, fds.from_server), log=log.append)
        elif listener is not None:
            client = Client(stream=listener.fileno(), timeout=30, log=log.append)
        else:
            client = Client(stream=(p.stdin.fileno(), p.stdout.fileno()), log=log.append)
        KEEP.append(client)
        hello = "".join(log)
        m = re.search(r'"trax\.version=(\d+)"', hello)
        res["handshake"] = {
            "name": client.tracker_name,
            "regions": list(client.region_formats),
            "images": list(client.image_formats),
            "channels": list(client.channels),
            "multiobject": bool(client.get("multiobject")),
            "version": int(m.group(1)) if m else None,
            "custom": {k: str(v) for k, v in client._custom.items()},
        }
        for step_i, step in enumerate(spec.get("steps", [])):
            op = step["op"]
            if op == "init":
                objs = [(region_of(r, Rectangle, Polygon), {}) for r in step["objects"]]
                reply, _ = client.initialize({"color": FileImage.create(step["image"])}, objs, step.get("props", {}))
            elif op == "frame":
                add = [(region_of(r, Rectangle, Polygon), {}) for r in step.get("add", [])]
                reply, _ = client.frame({"color": FileImage.create(step["image"])}, {}, add)
            elif op == "quit":
                client.quit()
                continue
            elif op == "eof":
                if fds is not None:
                    os.close(fds.to_server)
                else:
                    p.stdin.close()
                continue
            else:
                raise ValueError("unknown op %r" % op)
            KEEP.append(reply)
            res["replies"].append([dict(describe(r), props={k: str(v) for k, v in pr.items()}) for r, pr in reply])
    except TraxException as e:
        res["error"] = "TraxException: %s" % e
        res["error_step"] = step_i
    res["exit"], res["exit_s"] = wait_exit(p, 5)
    if fds is not None:
        res.update(fds.inspect())
    if outfile is not None:
        outfile.seek(0)
        data = outfile.read()
        res["output_bytes"] = len(data)
        res["output"] = data.decode("utf-8", "replace")[-8000:]
    else:
        text = "".join(log)
        res["output_bytes"] = len(text)
        res["output"] = text[-8000:]


def main():
    with open(sys.argv[1]) as f:
        spec = json.load(f)
    env = dict(os.environ)
    env.update(spec.get("env", {}))
    res = {}
    dog = Watchdog(float(spec.get("timeout", 60)))
    try:
        if spec.get("raw_hello"):
            raw_hello(spec, env, res, dog)
        else:
            session(spec, env, res, dog)
    except Exception as e:  # reported to the test, which fails with this text
        res.setdefault("error", "%s: %s" % (type(e).__name__, e))
    dog.cancel()
    if dog.fired:
        res["timed_out"] = True
        res["error"] = "timeout: the session took longer than %ss; server killed (%s)" % (
            spec.get("timeout", 60), res.get("error", "no error before"))
    print("RESULT " + json.dumps(res), flush=True)
    # Skip interpreter teardown: the bindings may double-free after an error.
    os._exit(0)


if __name__ == "__main__":
    main()
