#!/usr/bin/env python3
"""Load test for nbflipd (not part of ctest; loopback only; bounded in time).

Starts nbflipd from BUILD_DIR on a fresh data dir and an ephemeral loopback port with two
workers, keeps two jobs running, queues 1000 more, opens 200 concurrent event streams, and
measures GET /v1/jobs/{id} latency meanwhile. Prints one JSON report on stdout:
p50/p99/max latency, errors, streams that stayed open, and the daemon's peak RSS (VmHWM).

    scripts/loadtest.py BUILD_DIR [--queued 1000] [--streams 200] [--requests 8000]
                        [--store postgresql://...]   (default: the embedded SQLite store)
"""

import argparse
import http.client
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def scene(name, frames, resolution):
    return {"name": name,
            "domain": {"min": [0, 0, 0], "max": [1, 1, 0.25], "resolution": resolution},
            "time": {"duration": frames / 30.0, "fps": 30},
            "fluids": [{"shape": "box", "min": [0, 0, 0], "max": [0.25, 0.5, 0.25]}],
            "output": {"surface_vdb": True, "surface_mesh": "none", "preview_png": False,
                       "checkpoint_every": 0}}


class Conn:
    """One keep-alive connection per thread."""

    def __init__(self, port):
        self.port = port
        self.c = http.client.HTTPConnection("127.0.0.1", port, timeout=30)

    def call(self, method, path, body=None):
        headers = {"Content-Type": "application/json"} if body is not None else {}
        for attempt in range(2):
            try:
                self.c.request(method, path, body=body, headers=headers)
                r = self.c.getresponse()
                data = r.read()
                return r.status, data
            except (http.client.HTTPException, OSError):
                # The server closed an idle keep-alive connection: reconnect once.
                self.c.close()
                self.c = http.client.HTTPConnection("127.0.0.1", self.port, timeout=30)
                if attempt:
                    raise
        return 0, b""


def start_daemon(build, data, log, store):
    exe = os.path.join(build, "server", "nbflipd")
    proc = subprocess.Popen([exe, "--listen", "127.0.0.1:0", "--data-dir", data, "--workers", "2",
                             "--threads-per-job", "1", "--max-queued", "5000", "--store", store],
                            stderr=open(log, "wb"))
    deadline = time.time() + 30
    while time.time() < deadline:
        with open(log, "rb") as f:
            for line in f:
                try:
                    j = json.loads(line)
                except ValueError:
                    continue
                if j.get("msg") == "listening":
                    return proc, j["port"]
        if proc.poll() is not None:
            raise SystemExit("nbflipd exited: see " + log)
        time.sleep(0.05)
    proc.kill()
    raise SystemExit("nbflipd did not start")


def peak_rss_kib(pid):
    with open("/proc/%d/status" % pid) as f:
        for line in f:
            if line.startswith("VmHWM:"):
                return int(line.split()[1])
    return -1


def percentile(values, p):
    if not values:
        return None
    s = sorted(values)
    return s[min(len(s) - 1, int(round(p / 100.0 * (len(s) - 1))))]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("build", help="build directory holding server/nbflipd")
    ap.add_argument("--queued", type=int, default=1000)
    ap.add_argument("--streams", type=int, default=200)
    ap.add_argument("--requests", type=int, default=8000)
    ap.add_argument("--time-limit", type=float, default=300, help="seconds for the whole test")
    ap.add_argument("--store", default="sqlite", help="sqlite, or a postgresql:// URL (an empty database)")
    args = ap.parse_args()

    work = tempfile.mkdtemp(prefix="nbflipd-load-")
    started = time.time()
    proc, port = start_daemon(args.build, os.path.join(work, "data"), os.path.join(work, "log"),
                              args.store)
    report = {"port": port, "store": args.store.split("://")[0], "queued_target": args.queued,
              "streams_target": args.streams}
    try:
        main_conn = Conn(port)
        # Two long jobs keep both workers busy for the whole test.
        running = []
        for i in range(2):
            st, body = main_conn.call("POST", "/v1/jobs", json.dumps(scene("long%d" % i, 3000, 24)))
            assert st == 201, (st, body)
            running.append(json.loads(body)["id"])
        t0 = time.time()
        queued = []
        small = json.dumps(scene("queued", 2, 8))
        for i in range(args.queued):
            st, body = main_conn.call("POST", "/v1/jobs", small)
            assert st == 201, (st, body)
            queued.append(json.loads(body)["id"])
        report["submit_seconds_per_job"] = (time.time() - t0) / max(1, args.queued)
        for jid in running:
            deadline = time.time() + 30
            while json.loads(main_conn.call("GET", "/v1/jobs/" + jid)[1])["status"] != "running":
                if time.time() > deadline:
                    raise SystemExit("job %s did not start" % jid)
                time.sleep(0.05)

        # 200 event streams: half on the running jobs, half on queued ones.
        stop = threading.Event()
        opened = []
        stream_errors = []
        events_seen = [0]
        lock = threading.Lock()

        def stream(jid):
            try:
                c = http.client.HTTPConnection("127.0.0.1", port, timeout=60)
                c.request("GET", "/v1/jobs/%s/events" % jid)
                r = c.getresponse()
                if r.status != 200:
                    stream_errors.append(r.status)
                    return
                with lock:
                    opened.append(jid)
                while not stop.is_set():
                    line = r.fp.readline()
                    if not line:
                        break
                    if line.startswith(b"id:"):
                        with lock:
                            events_seen[0] += 1
                c.close()
            except Exception as e:  # noqa: BLE001 - report every failure kind
                stream_errors.append(repr(e))

        threads = []
        for i in range(args.streams):
            jid = running[(i // 2) % 2] if i % 2 == 0 else queued[i % len(queued)]
            t = threading.Thread(target=stream, args=(jid,), daemon=True)
            t.start()
            threads.append(t)
        deadline = time.time() + 30
        while len(opened) + len(stream_errors) < args.streams and time.time() < deadline:
            time.sleep(0.05)
        report["streams_open"] = len(opened)
        report["stream_errors"] = stream_errors[:5]

        # Latency of GET /v1/jobs/{id} from 4 client threads while all of the above goes on.
        latencies = []
        errors = []

        def poll(n, offset):
            c = Conn(port)
            for k in range(n):
                jid = (running + queued)[(offset + k * 7) % (len(queued) + 2)]
                t = time.perf_counter()
                st, _ = c.call("GET", "/v1/jobs/" + jid)
                dt = time.perf_counter() - t
                with lock:
                    latencies.append(dt)
                    if st != 200:
                        errors.append(st)
                if time.time() - started > args.time_limit:
                    return

        pollers = [threading.Thread(target=poll, args=(args.requests // 4, i)) for i in range(4)]
        t0 = time.time()
        for t in pollers:
            t.start()
        for t in pollers:
            t.join()
        wall = time.time() - t0
        report["requests"] = len(latencies)
        report["request_errors"] = len(errors)
        report["requests_per_second"] = len(latencies) / wall if wall > 0 else None
        report["latency_ms"] = {"p50": 1000 * percentile(latencies, 50),
                                "p99": 1000 * percentile(latencies, 99),
                                "max": 1000 * max(latencies)}
        st, body = main_conn.call("GET", "/v1/jobs/" + running[0])
        report["running_job_progress"] = json.loads(body)["progress"]
        report["events_seen"] = events_seen[0]
        st, body = main_conn.call("GET", "/metrics")
        report["metrics_queue_depth"] = [l for l in body.decode().splitlines()
                                         if l.startswith("nbflip_queue_depth")]
        report["peak_rss_mib"] = peak_rss_kib(proc.pid) / 1024.0
        stop.set()
    finally:
        proc.send_signal(signal.SIGTERM)
        try:
            report["daemon_exit"] = proc.wait(timeout=60)
        except subprocess.TimeoutExpired:
            proc.kill()
            report["daemon_exit"] = "killed after 60 s"
        report["total_seconds"] = time.time() - started
        print(json.dumps(report, indent=1))
        shutil.rmtree(work, ignore_errors=True)
    return 0 if report.get("request_errors") == 0 and report.get("daemon_exit") == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
