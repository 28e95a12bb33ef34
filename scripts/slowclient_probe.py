#!/usr/bin/env python3
"""Slow-client probe for nbflipd (not part of ctest; loopback only; bounded in time).

Starts NBFLIPD on a fresh data dir and an ephemeral loopback port, keeps one job running and
measures, in order:
  1. GET /healthz and GET /v1/jobs/{id} latency on an idle daemon;
  2. the same while STREAMS event streams are open and DRIBBLERS connections send their request
     heads a byte every 50 ms (issue 13, problem 4);
  3. the daemon's RSS before and after an 80 MB flood of header lines and a 200 MB header line.
Prints one JSON report on stdout. Run it for two binaries to compare transports:

    scripts/slowclient_probe.py build/server/nbflipd [--streams 300] [--dribblers 64] \
        [--extra "--max-connections-per-client 1000"]
"""

import argparse
import http.client
import json
import os
import shutil
import signal
import socket
import subprocess
import tempfile
import threading
import time


def scene(frames):
    return {"name": "probe",
            "domain": {"min": [0, 0, 0], "max": [1, 1, 1], "resolution": 8},
            "time": {"duration": frames / 10.0, "fps": 10},
            "fluids": [{"shape": "box", "min": [0, 0, 0], "max": [0.5, 0.5, 1]}],
            "output": {"surface_vdb": False, "preview_png": False}}


def percentile(values, p):
    if not values:
        return None
    ordered = sorted(values)
    return round(ordered[min(len(ordered) - 1, int(p / 100.0 * len(ordered)))] * 1000, 1)


def timed_gets(port, path, count, timeout):
    """Latencies (s) of `count` GETs, each on a fresh connection; failures counted apart."""
    took, failed = [], 0
    for _ in range(count):
        start = time.monotonic()
        try:
            c = http.client.HTTPConnection("127.0.0.1", port, timeout=timeout)
            c.request("GET", path)
            r = c.getresponse()
            r.read()
            c.close()
            if r.status != 200:
                failed += 1
                continue
        except OSError:
            failed += 1
            continue
        took.append(time.monotonic() - start)
    return {"p50_ms": percentile(took, 50), "p99_ms": percentile(took, 99),
            "max_ms": round(max(took) * 1000, 1) if took else None, "failed": failed}


def rss(pid):
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) // 1024
    return -1


def flood(port, prefix, unit, total):
    s = socket.create_connection(("127.0.0.1", port), timeout=60)
    block = unit * (65536 // len(unit) + 1)
    answer = [b""]

    def read():
        try:
            while b"\r\n\r\n" not in answer[0]:
                d = s.recv(4096)
                if not d:
                    break
                answer[0] += d
        except OSError:
            pass
    reader = threading.Thread(target=read)
    reader.start()
    start = time.monotonic()
    try:
        s.sendall(prefix)
        sent = 0
        while sent < total and reader.is_alive():
            s.sendall(block)
            sent += len(block)
        s.sendall(b"\r\n\r\n")
    except OSError:
        pass
    reader.join(60)
    s.close()
    status = answer[0].split(b"\r\n", 1)[0].decode(errors="replace")
    return {"status": status, "seconds": round(time.monotonic() - start, 2)}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("nbflipd")
    ap.add_argument("--streams", type=int, default=300)
    ap.add_argument("--dribblers", type=int, default=64)
    ap.add_argument("--requests", type=int, default=200)
    ap.add_argument("--extra", default="", help="more nbflipd arguments")
    args = ap.parse_args()

    data = tempfile.mkdtemp(prefix="nbflip-probe-")
    log = open(os.path.join(data, "nbflipd.log"), "w+")
    daemon = subprocess.Popen([args.nbflipd, "--listen", "127.0.0.1:0", "--data-dir", data,
                               "--threads-per-job", "1"] + args.extra.split(), stderr=log)
    sockets = []
    try:
        port = None
        for _ in range(300):
            log.seek(0)
            for line in log:
                j = json.loads(line)
                if j.get("msg") == "listening":
                    port = j["port"]
            if port:
                break
            time.sleep(0.05)
        c = http.client.HTTPConnection("127.0.0.1", port, timeout=30)
        c.request("POST", "/v1/jobs", json.dumps(scene(4000)), {"Content-Type": "application/json"})
        job = json.loads(c.getresponse().read())["id"]
        time.sleep(1)
        report = {"uptime": open("/proc/loadavg").read().split()[:3]}
        report["idle"] = {"healthz": timed_gets(port, "/healthz", args.requests, 30),
                          "job": timed_gets(port, f"/v1/jobs/{job}", args.requests, 30)}

        opened = 0
        for _ in range(args.streams):
            s = socket.create_connection(("127.0.0.1", port), timeout=30)
            s.sendall(f"GET /v1/jobs/{job}/events HTTP/1.1\r\nHost: x\r\n\r\n".encode())
            sockets.append(s)
            opened += 1
        dribblers = [socket.create_connection(("127.0.0.1", port), timeout=30)
                     for _ in range(args.dribblers)]
        sockets += dribblers
        stop = threading.Event()

        def dribble():
            head = b"GET /healthz HTTP/1.1\r\nHost: x\r\nX-Slow: "
            i = 0
            while not stop.is_set():
                byte = head[i:i + 1] or b"a"
                i += 1
                for d in dribblers:
                    try:
                        d.send(byte)
                    except OSError:
                        pass
                time.sleep(0.05)
        t = threading.Thread(target=dribble)
        t.start()
        time.sleep(1)
        report["slow_clients"] = {
            "streams": opened, "dribblers": args.dribblers,
            "healthz": timed_gets(port, "/healthz", max(5, args.requests // 10), 30),
            "job": timed_gets(port, f"/v1/jobs/{job}", max(5, args.requests // 10), 30)}
        stop.set()
        t.join()
        for s in sockets:
            s.close()
        sockets = []
        time.sleep(1)

        before = rss(daemon.pid)
        report["flood_80MB_header_lines"] = flood(port, b"GET /healthz HTTP/1.1\r\nHost: x\r\n",
                                                  b"X-Padding: " + b"a" * 50 + b"\r\n", 80 << 20)
        report["flood_200MB_header_line"] = flood(
            port, b"GET /healthz HTTP/1.1\r\nHost: x\r\nX-Big: ", b"a", 200 << 20)
        time.sleep(0.5)
        report["rss_mb"] = {"before_floods": before, "after_floods": rss(daemon.pid)}
        print(json.dumps(report, indent=1))
    finally:
        for s in sockets:
            s.close()
        daemon.send_signal(signal.SIGTERM)
        try:
            daemon.wait(30)
        except subprocess.TimeoutExpired:
            daemon.kill()
            daemon.wait()
        shutil.rmtree(data, ignore_errors=True)


if __name__ == "__main__":
    main()
