#!/usr/bin/env python3
"""scripts/bench_table.py over a directory like the one bench.sh --filter leaves: one program's
JSON with results, the others empty (their programs matched nothing). The table must list the
results and the roofline, name the empty files as skipped, and still fail on a file that is
neither empty nor JSON."""
import json
import pathlib
import subprocess
import sys
import tempfile

TABLE = pathlib.Path(__file__).resolve().parents[2] / "scripts" / "bench_table.py"

ROOFLINE = {
    "context": {"date": "2026-12-25T03:27:01+00:00", "num_cpus": 2, "mhz_per_cpu": 2096,
                "load_avg": [1.0, 1.0, 1.09]},
    "benchmarks": [
        {"name": "BM_Triad/1/iterations:1", "run_name": "BM_Triad/1/iterations:1",
         "run_type": "iteration", "iterations": 1, "real_time": 915.0, "cpu_time": 914.0,
         "time_unit": "ms", "triad_gbps": 36.8},
        {"name": "BM_Roofline/nbflip/128/1/iterations:3/real_time",
         "run_name": "BM_Roofline/nbflip/128/1/iterations:3/real_time", "run_type": "iteration",
         "iterations": 3, "real_time": 565.0, "cpu_time": 565.0, "time_unit": "ms",
         "ms_forces": 1.43, "mb_forces": 50.7, "gbps_forces": 35.4, "triad_pct_forces": 96.0,
         "triad_gbps": 36.8},
    ],
}


def run(directory):
    return subprocess.run([sys.executable, str(TABLE), str(directory)], capture_output=True,
                          text=True)


def main():
    with tempfile.TemporaryDirectory() as tmp:
        d = pathlib.Path(tmp)
        (d / "bench_roofline.json").write_text(json.dumps(ROOFLINE))
        for empty in ("bench_phases", "bench_frames", "bench_pressure"):
            (d / f"{empty}.json").write_text("")
        r = run(d)
        assert r.returncode == 0, f"exit {r.returncode}: {r.stderr}"
        assert "BM_Roofline" in r.stdout or "Roofline" in r.stdout, r.stdout
        assert "Triad" in r.stdout, r.stdout
        assert "forces" in r.stdout, r.stdout
        for empty in ("bench_phases", "bench_frames", "bench_pressure"):
            assert f"{empty}.json: empty" in r.stderr, r.stderr
        (d / "bench_frames.json").write_text("{not json")
        r = run(d)
        assert r.returncode != 0 and "bench_frames.json: not a Google Benchmark JSON file" in (
            r.stdout + r.stderr), (r.returncode, r.stdout, r.stderr)
    print("bench_table: empty results skipped, the rest tabled, a broken file rejected")


if __name__ == "__main__":
    main()
