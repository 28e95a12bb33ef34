#!/usr/bin/env python3
"""Submit a scene to nbflipd, follow its progress, download the frames.

Standard library only. The scene's meshes (any "mesh" that is not builtin:) are read relative to
the scene file and uploaded as multipart parts named exactly as the scene refers to them.
Progress comes from the job's Server-Sent Events stream; a dropped stream (daemon restart)
reconnects with Last-Event-ID, so no event is missed or seen twice.

Exit codes: 0 the job succeeded (and its files were downloaded), 1 it failed or was cancelled
or the server could not be reached, 2 the server refused the scene (the problems are printed).
"""

import argparse
import json
import os
import sys
import time
import urllib.error
import urllib.parse
import urllib.request
import uuid

TERMINAL = ("succeeded", "failed", "cancelled")


class Problem(Exception):
    """An RFC 9457 problem answer (or a transport error) from the server."""

    def __init__(self, status, body):
        self.status = status
        self.body = body
        super().__init__(body.get("detail", "HTTP %d" % status))

    def describe(self):
        lines = ["nbflipd: %s (HTTP %d)" % (self.body.get("detail", "error"), self.status)]
        for e in self.body.get("errors", []):
            lines.append("  %s: %s" % (e.get("pointer") or "(document)", e.get("reason")))
        return "\n".join(lines)


class Client:
    def __init__(self, server, token=None, timeout=60):
        self.server = server.rstrip("/")
        self.token = token
        self.timeout = timeout

    def request(self, method, path, body=None, headers=None, stream=False):
        headers = dict(headers or {})
        if self.token:
            headers["Authorization"] = "Bearer " + self.token
        req = urllib.request.Request(self.server + path, data=body, method=method, headers=headers)
        try:
            return urllib.request.urlopen(req, timeout=self.timeout)
        except urllib.error.HTTPError as e:
            raw = e.read()
            try:
                problem = json.loads(raw)
            except ValueError:
                problem = {"detail": raw.decode("utf-8", "replace") or e.reason}
            raise Problem(e.code, problem) from None
        except (urllib.error.URLError, OSError) as e:
            raise Problem(0, {"detail": "cannot reach %s: %s" % (self.server, e)}) from None

    def json(self, method, path, body=None, headers=None):
        with self.request(method, path, body, headers) as r:
            return json.loads(r.read())

    def events(self, job_id, last_id=0):
        """Yields (id, type, data) until the server closes the stream."""
        headers = {"Accept": "text/event-stream"}
        if last_id:
            headers["Last-Event-ID"] = str(last_id)
        with self.request("GET", "/v1/jobs/%s/events" % job_id, headers=headers) as r:
            event = {}
            for raw in r:
                line = raw.decode("utf-8").rstrip("\r\n")
                if not line:
                    if "data" in event:
                        yield int(event.get("id", 0)), event.get("event", "message"), \
                            json.loads(event["data"])
                    event = {}
                elif line.startswith(":"):
                    continue  # keep-alive comment
                else:
                    key, _, value = line.partition(":")
                    event[key] = value[1:] if value.startswith(" ") else value


def mesh_references(scene):
    """Mesh names the scene uses that must be uploaded (not builtin)."""
    names = []
    for group in ("fluids", "emitters", "obstacles"):
        for item in scene.get(group, []) or []:
            if isinstance(item, dict) and item.get("shape") == "mesh":
                name = item.get("mesh")
                if isinstance(name, str) and not name.startswith("builtin:") and name not in names:
                    names.append(name)
    return names


def multipart(fields):
    """fields: [(name, filename, content_type, bytes)] -> (body, content type)."""
    boundary = "nbflip-" + uuid.uuid4().hex
    out = []
    for name, filename, ctype, data in fields:
        out.append(("--%s\r\n" % boundary).encode())
        disposition = 'form-data; name="%s"' % name.replace('"', "%22")
        if filename:
            disposition += '; filename="%s"' % filename.replace('"', "%22")
        out.append(("Content-Disposition: %s\r\nContent-Type: %s\r\n\r\n" % (disposition, ctype))
                   .encode())
        out.append(data)
        out.append(b"\r\n")
    out.append(("--%s--\r\n" % boundary).encode())
    return b"".join(out), "multipart/form-data; boundary=" + boundary


def submit(client, scene_path, resolution=None, frames=None, idempotency_key=None):
    with open(scene_path, "rb") as f:
        text = f.read()
    scene = json.loads(text)
    if resolution is not None:
        scene.setdefault("domain", {})["resolution"] = resolution
    if frames is not None:
        fps = scene.setdefault("time", {}).get("fps", 30)
        scene["time"]["duration"] = frames / float(fps)
    document = json.dumps(scene).encode()
    headers = {}
    if idempotency_key:
        headers["Idempotency-Key"] = idempotency_key
    meshes = mesh_references(scene)
    if not meshes:
        headers["Content-Type"] = "application/json"
        return client.json("POST", "/v1/jobs", document, headers)
    base = os.path.dirname(os.path.abspath(scene_path))
    parts = [("scene", "scene.json", "application/json", document)]
    for name in meshes:
        with open(os.path.join(base, name), "rb") as f:
            parts.append((name, os.path.basename(name), "application/octet-stream", f.read()))
    body, ctype = multipart(parts)
    headers["Content-Type"] = ctype
    return client.json("POST", "/v1/jobs", body, headers)


def draw(progress, status, quiet):
    if quiet:
        return
    fraction = progress.get("fraction") or 0.0
    width = 30
    filled = int(round(fraction * width))
    frame = progress.get("frame")
    eta = progress.get("eta_seconds")
    text = "\r[%s%s] %3d%%  frame %s/%s  t=%.2fs  %s%s" % (
        "#" * filled, "." * (width - filled), int(fraction * 100),
        "-" if frame is None else frame, progress.get("frames", "?"),
        progress.get("sim_time") or 0.0,
        ("eta %ds" % eta) if eta is not None else "", " " + status if status else "")
    sys.stderr.write(text.ljust(78))
    sys.stderr.flush()


def follow(client, job, quiet=False, retries=30):
    """Follows the job's events until it is terminal; returns the final status."""
    job_id = job["id"]
    last_id = 0
    status = job["status"]
    progress = job.get("progress", {})
    failures = 0
    while True:
        try:
            for event_id, kind, data in client.events(job_id, last_id):
                last_id = event_id
                failures = 0
                if kind == "progress":
                    progress = data
                elif kind == "status":
                    status = data["status"]
                    if data.get("error"):
                        sys.stderr.write("\nnbflipd: job error: %s\n" % data["error"])
                draw(progress, status, quiet)
            if status in TERMINAL:
                break
        except Problem as p:
            if 400 <= p.status < 500:
                raise
            failures += 1
        except (OSError, ValueError):
            failures += 1
        # The stream ended without a terminal status (daemon restarted): look, then resume.
        try:
            status = client.json("GET", "/v1/jobs/" + job_id)["status"]
            if status in TERMINAL:
                break
        except Problem as p:
            if 400 <= p.status < 500:
                raise
        if failures > retries:
            raise Problem(0, {"detail": "lost the event stream of job " + job_id})
        time.sleep(min(5.0, 0.5 * (failures + 1)))
    if not quiet:
        sys.stderr.write("\n")
    return status


def download(client, job_id, out_dir, quiet=False):
    """Downloads every file of every finished frame, plus stats.json; returns the file count."""
    os.makedirs(out_dir, exist_ok=True)
    listing = client.json("GET", "/v1/jobs/%s/frames" % job_id)
    count = 0
    for frame in listing["frames"]:
        for name, url in sorted(frame["files"].items()):
            stem, ext = os.path.splitext(name)
            target = os.path.join(out_dir, "%s_%04d%s" % (stem, frame["frame"], ext))
            tmp = target + ".part"
            with client.request("GET", urllib.parse.quote(url)) as r, open(tmp, "wb") as f:
                while True:
                    chunk = r.read(1 << 16)
                    if not chunk:
                        break
                    f.write(chunk)
            os.replace(tmp, target)
            count += 1
        if not quiet:
            sys.stderr.write("\rdownloaded frame %d/%d" % (frame["frame"], listing["count"] - 1))
            sys.stderr.flush()
    stats = client.json("GET", "/v1/jobs/%s/stats" % job_id)
    with open(os.path.join(out_dir, "stats.json"), "w") as f:
        json.dump(stats, f, indent=1)
    if not quiet:
        sys.stderr.write("\n")
    return count


def main(argv=None):
    parser = argparse.ArgumentParser(
        description="Submit a scene to nbflipd, show its progress, download all frames.")
    parser.add_argument("scene", help="scene JSON file (meshes are read relative to it)")
    parser.add_argument("--server", default=os.environ.get("NBFLIP_SERVER", "http://127.0.0.1:8080"),
                        help="daemon URL (default $NBFLIP_SERVER or http://127.0.0.1:8080)")
    parser.add_argument("--token", default=os.environ.get("NBFLIP_TOKEN"),
                        help="bearer token (default $NBFLIP_TOKEN)")
    parser.add_argument("--out", help="download directory (default out/<job name>)")
    parser.add_argument("--resolution", type=int, help="override domain.resolution")
    parser.add_argument("--frames", type=int, help="override the frame count (sets time.duration)")
    parser.add_argument("--idempotency-key", help="resubmitting with the same key returns the same job")
    parser.add_argument("--no-download", action="store_true", help="only follow the progress")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    args = parser.parse_args(argv)

    client = Client(args.server, args.token)
    try:
        job = submit(client, args.scene, args.resolution, args.frames, args.idempotency_key)
        if not args.quiet:
            sys.stderr.write("job %s (%s) %s\n" % (job["id"], job["name"], job["status"]))
        status = follow(client, job, args.quiet)
        if not args.no_download:
            out = args.out or os.path.join("out", job["name"])
            n = download(client, job["id"], out, args.quiet)
            if not args.quiet:
                sys.stderr.write("%d files in %s\n" % (n, out))
    except Problem as p:
        sys.stderr.write(p.describe() + "\n")
        return 2 if p.status in (400, 413, 415, 422) else 1
    except (OSError, ValueError) as e:
        sys.stderr.write("nbflip_client: %s\n" % e)
        return 1
    print(json.dumps({"id": job["id"], "status": status}))
    return 0 if status == "succeeded" else 1


if __name__ == "__main__":
    sys.exit(main())
