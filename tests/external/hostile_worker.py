#!/usr/bin/env python3
"""A worker for calibench's external-method tests, written against PROTOCOL.md with the
standard library only (no calibench package). It answers T_est = T_init, and misbehaves in
the way MODE names on its TRIGGER-th trial (1-based), once per test: before misbehaving it
creates MARKER, and a worker that finds MARKER behaves.

    hostile_worker.py MODE TRIGGER MARKER
"""
import hashlib
import json
import os
import signal
import sys
import time

mode, trigger, marker = sys.argv[1], int(sys.argv[2]), sys.argv[3]
out = sys.stdout


def send(message, end="\n"):
    out.write(json.dumps(message) + end)
    out.flush()


hello = json.loads(sys.stdin.readline())
print(f"hostile worker {os.getpid()} mode {mode}; calibench said {hello}", file=sys.stderr)
print(f"cwd={os.getcwd()}", file=sys.stderr)
print("env=" + ",".join(sorted(os.environ)), file=sys.stderr)
protocol = 99 if mode == "bad_handshake" else 1
send({"type": "hello", "protocol": protocol, "method": "hostile", "version": "1",
      "extra_frames": mode == "extra_frames"})

def claim(path):
    """True for the one worker that creates `path` (atomically, among parallel workers)."""
    try:
        os.close(os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY))
        return True
    except FileExistsError:
        return False


n = 0
for line in sys.stdin:
    msg = json.loads(line)
    if msg["type"] == "shutdown":
        break
    n += 1
    reply = {"type": "result", "id": msg["id"], "ok": True, "T_est": msg["T_init"],
             "diagnostics": {"pid": os.getpid(), "has_range": int("range" in msg),
                             "n_extra": len(msg.get("extra_frames", [])),
                             "n_points": msg["frame"]["n_points"],
                             "scan_bytes": os.path.getsize(msg["frame"]["scan"]),
                             # which files: a number naming the frame's folder
                             "files_id": int(hashlib.sha1(os.path.dirname(
                                 msg["frame"]["scan"]).encode()).hexdigest()[:12], 16),
                             "camera_keys": len(json.load(open(msg["frame"]["camera_file"])))}}
    if n == trigger and claim(marker):
        if mode == "hang":
            time.sleep(3600)
        elif mode == "crash":
            os.kill(os.getpid(), signal.SIGSEGV)
        elif mode == "exit":
            sys.exit(3)
        elif mode == "garbage":
            out.write("Traceback (most recent call last): this is not JSON\n")
            out.flush()
            continue
        elif mode == "partial":
            out.write('{"type": "result", "id": ')
            out.flush()
            sys.exit(0)
        elif mode == "wrong_id":
            reply["id"] = msg["id"] + 1000
        elif mode == "nan":
            reply["T_est"] = [[float("nan")] * 4] * 4  # json writes NaN
        elif mode == "non_orthonormal":
            reply["T_est"] = [[v * (1.0 + 1e-4) if c < 3 and r < 3 else v
                               for c, v in enumerate(row)] for r, row in enumerate(msg["T_init"])]
        elif mode == "stray":
            out.write("loading weights ... done\n")  # a print() to stdout
            out.flush()
        elif mode == "stray_after":
            send(reply)
            out.write("trial done\n")
            out.flush()
            continue
        elif mode == "fail":
            reply = {"type": "result", "id": msg["id"], "ok": False,
                     "failure_reason": "not enough edges"}
    if mode == "tiny_error":
        # Within 1e-6 of orthonormal: accepted and returned exactly as sent.
        T = msg["T_init"]
        T[0][0] += 5e-8
        reply["T_est"] = T
    send(reply)
