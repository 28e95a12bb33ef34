#!/usr/bin/env python3
"""API contract checks with independent npm tools (pinned), run by ctest.

  contract_test.py tools BUILD_DIR            install the tools into BUILD_DIR/npm-tools
  contract_test.py dredd BUILD_DIR NBFLIPD    Dredd against a live nbflipd on a loopback port
  contract_test.py lint BUILD_DIR             @redocly/cli lint: no errors, no warnings
  contract_test.py typescript BUILD_DIR       openapi-typescript: the scene body is typed
  contract_test.py embedded                   openapi.yaml embeds the current scene schema

Exit 77 (ctest's skip) with the reason printed when npm or the registry is not reachable.
"""
import json
import os
import pathlib
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time

SOURCE = pathlib.Path(__file__).resolve().parents[2]
SPEC = SOURCE / "api" / "openapi.yaml"
TOOLS = {"dredd": "14.1.0", "@redocly/cli": "2.77.0", "openapi-typescript": "7.13.0"}
SKIP = 77


def tool(build, name):
    return pathlib.Path(build) / "npm-tools" / "node_modules" / ".bin" / name


def installed(build):
    root = pathlib.Path(build) / "npm-tools" / "node_modules"
    for package, version in TOOLS.items():
        try:
            if json.loads((root / package / "package.json").read_text())["version"] != version:
                return False
        except (OSError, ValueError, KeyError):
            return False
    return True


def install(build):
    if installed(build):
        print("npm tools already installed:", ", ".join("%s@%s" % kv for kv in TOOLS.items()))
        return 0
    if not shutil.which("npm"):
        print("SKIP: npm is not installed (scripts/setup.sh installs it)")
        return SKIP
    prefix = pathlib.Path(build) / "npm-tools"
    prefix.mkdir(parents=True, exist_ok=True)
    start = time.time()
    cmd = ["npm", "install", "--no-audit", "--no-fund", "--prefix", str(prefix)]
    cmd += ["%s@%s" % kv for kv in TOOLS.items()]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        print(proc.stdout[-2000:], proc.stderr[-2000:])
        print("SKIP: npm install failed (is the npm registry reachable?)")
        return SKIP
    print("installed %s in %.1f s" % (", ".join("%s@%s" % kv for kv in TOOLS.items()),
                                       time.time() - start))
    return 0


def need_tools(build):
    if not installed(build):
        print("SKIP: the npm tools are not installed (ApiContract.NpmTools could not install them)")
        sys.exit(SKIP)


def start_daemon(nbflipd, data):
    log = open(data / "nbflipd.log", "w+")
    proc = subprocess.Popen([nbflipd, "--listen", "127.0.0.1:0", "--data-dir", str(data / "store"),
                             "--workers", "1", "--threads-per-job", "1"],
                            stdout=log, stderr=subprocess.STDOUT)
    for _ in range(200):
        log.seek(0)
        m = re.search(r'"msg":"listening".*?"port":(\d+)|"port":(\d+).*?"msg":"listening"',
                      log.read())
        if m:
            return proc, int(m.group(1) or m.group(2))
        if proc.poll() is not None:
            break
        time.sleep(0.05)
    proc.kill()
    log.seek(0)
    sys.exit("nbflipd did not start:\n" + log.read())


def dredd(build, nbflipd):
    need_tools(build)
    with tempfile.TemporaryDirectory(prefix="nbflip_contract_") as tmp:
        data = pathlib.Path(tmp)
        proc, port = start_daemon(nbflipd, data)
        try:
            url = "http://127.0.0.1:%d" % port
            env = dict(os.environ, NBFLIP_CONTRACT_URL=url)
            cmd = [str(tool(build, "dredd")), str(SPEC), url,
                   "--hookfiles", str(SOURCE / "tests" / "contract" / "dredd_hooks.js"),
                   "--language", "nodejs", "--loglevel", "warning", "--reporter", "dot"]
            out = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=600)
        finally:
            proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        text = re.sub(r"\x1b\[[0-9;]*m", "", out.stdout + out.stderr)
        text = "\n".join(l for l in text.splitlines() if "API description parser warning" not in l)
        print(text[-8000:])
        m = re.search(r"complete: (\d+ passing[^\n]*)", text)
        summary = m.group(1) if m else ""
        passed = int(re.search(r"(\d+) passing", summary).group(1)) if "passing" in summary else 0
        failed = re.search(r"([1-9]\d*) (failing|errors?)", summary)
        if out.returncode != 0 or failed or passed < 12:
            print("FAIL: dredd exit %d, summary %r (at least 12 transactions must pass)"
                  % (out.returncode, summary))
            return 1
        print("dredd: %s" % summary)
        return 0


def lint(build):
    need_tools(build)
    out = subprocess.run([str(tool(build, "redocly")), "lint", str(SPEC), "--format", "stylish"],
                         capture_output=True, text=True, cwd=SOURCE / "api")
    text = out.stdout + out.stderr
    print(text[-4000:])
    if out.returncode != 0 or re.search(r"You have \d+ (warning|error)", text):
        print("FAIL: redocly lint reported problems")
        return 1
    if "valid" not in text:
        print("FAIL: redocly lint did not say the description is valid")
        return 1
    return 0


def typescript(build):
    need_tools(build)
    with tempfile.TemporaryDirectory(prefix="nbflip_ts_") as tmp:
        target = pathlib.Path(tmp) / "api.d.ts"
        out = subprocess.run([str(tool(build, "openapi-typescript")), str(SPEC), "-o", str(target)],
                             capture_output=True, text=True)
        print(out.stdout + out.stderr)
        if out.returncode != 0:
            return 1
        ts = target.read_text()
    body = re.search(r"createJob: \{.*?requestBody: \{\s*content: \{(.*?)\n\s{12}\};", ts, re.S)
    if not body:
        print("FAIL: no createJob request body in the generated types")
        return 1
    if 'components["schemas"]["Scene"]' not in body.group(1):
        print("FAIL: the createJob JSON body is not the Scene schema:\n" + body.group(1))
        return 1
    scene = re.search(r"\n        Scene: \{(.*?)\n        \};", ts, re.S)
    if not scene or "Record<string, never>" in scene.group(1) or "domain:" not in scene.group(1):
        print("FAIL: components.schemas.Scene is not a typed object")
        return 1
    print("createJob's body is components[\"schemas\"][\"Scene\"] with typed fields")
    return 0


def embedded():
    return subprocess.run([sys.executable, str(SOURCE / "scripts" / "embed_scene_schema.py"),
                           "--check"]).returncode


def main():
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    cmd = sys.argv[1]
    if cmd == "tools":
        return install(sys.argv[2])
    if cmd == "dredd":
        return dredd(sys.argv[2], sys.argv[3])
    if cmd == "lint":
        return lint(sys.argv[2])
    if cmd == "typescript":
        return typescript(sys.argv[2])
    if cmd == "embedded":
        return embedded()
    sys.exit(__doc__)


if __name__ == "__main__":
    sys.exit(main())
