#!/usr/bin/env python3
"""One Markdown table of every Google Benchmark JSON file in a directory (scripts/bench.sh).

    scripts/bench_table.py DIR [--write FILE]

Each benchmark name BM_<phase>[/<variant>]/<method>/<cells>[/<more args>] is split into the
benchmark (phase, variant and any further arguments), the method (pic, flip, apic, nbflip) and the
resolution (the first numeric argument); Google Benchmark's own suffixes (iterations:N,
min_time:T, real_time) are dropped. Times are real time per iteration in milliseconds. Counters
named phase_<name> hold seconds per substep and are shown in milliseconds. bench_roofline's
BM_Roofline entries (counters ms_P, mb_P, gbps_P, triad_pct_P per phase P, and triad_gbps) are
also printed as one roofline table per resolution and thread count. Standard library only.
"""
import argparse
import json
import math
import pathlib
import sys

METHODS = ("pic", "flip", "apic", "nbflip")
PROGRAM_ORDER = ("bench_phases", "bench_frames", "bench_pressure", "bench_roofline")
TO_MS = {"ns": 1e-6, "us": 1e-3, "ms": 1.0, "s": 1e3}
# Fields of a benchmark entry that are not user counters.
NOT_COUNTERS = {
    "name", "family_index", "per_family_instance_index", "run_name", "run_type", "repetitions",
    "repetition_index", "threads", "iterations", "real_time", "cpu_time", "time_unit",
    "aggregate_name", "aggregate_unit", "error_occurred", "error_message", "label",
    "bytes_per_second", "items_per_second",
}


COUNTER_SUFFIX = " (counter)"


def keep_repeated_keys(pairs):
    """json object hook: a user counter named like a standard field (bench_pressure's PCG
    "iterations") is written after it under the same key; keep both, the counter renamed."""
    out = {}
    for key, value in pairs:
        out[key + COUNTER_SUFFIX if key in out else key] = value
    return out


def split_name(name):
    """(benchmark, resolution or None, method or None) of a Google Benchmark run name."""
    parts, resolution, method = [], None, None
    for token in name.split("/"):
        if ":" in token or token in ("real_time", "manual_time"):
            continue
        if token.isdigit() and resolution is None:
            resolution = int(token)
        elif token in METHODS and method is None:
            method = token
        else:
            parts.append(token)
    return "/".join(parts), resolution, method


def number(x):
    """A counter value with three significant digits and an SI suffix."""
    if x == 0 or not math.isfinite(x):
        return f"{x:g}"
    if float(x).is_integer() and abs(x) < 1e4:
        return str(int(x))
    for scale, suffix in ((1e9, "G"), (1e6, "M"), (1e3, "k"), (1.0, "")):
        if abs(x) >= scale:
            return f"{x / scale:.3g}{suffix}"
    return f"{x:.3g}"


def milliseconds(ms):
    """Milliseconds with about three significant digits, never in exponent notation."""
    if ms >= 100:
        return f"{ms:.0f}"
    if ms >= 10:
        return f"{ms:.1f}"
    if ms >= 0.01:
        return f"{ms:.3g}"
    return "<0.01"


def counters_text(entry):
    out = []
    for key, value in entry.items():
        if key in NOT_COUNTERS or not isinstance(value, (int, float)) or isinstance(value, bool):
            continue
        key = key.removesuffix(COUNTER_SUFFIX)
        if key.startswith("phase_"):
            out.append(f"{key[len('phase_'):]} {milliseconds(value * 1e3)} ms")
        else:
            out.append(f"{key}={number(value)}")
    if "items_per_second" in entry:
        out.append(f"items/s={number(entry['items_per_second'])}")
    return ", ".join(out)


def load(directory):
    """Rows (program, benchmark, resolution, method, ms, iterations, counters) and the contexts."""
    rows, contexts = [], {}
    files = sorted(pathlib.Path(directory).glob("*.json"))
    for path in files:
        try:
            text = path.read_text()
            if not text.strip():
                # Google Benchmark writes nothing, and exits 0, when --benchmark_filter matches
                # none of a program's benchmarks (bench.sh passes one filter to every program).
                print(f"{path.name}: empty (no benchmark of {path.stem} matched the filter), "
                      "skipped", file=sys.stderr)
                continue
            doc = json.loads(text, object_pairs_hook=keep_repeated_keys)
        except (OSError, json.JSONDecodeError) as e:
            raise SystemExit(f"{path}: not a Google Benchmark JSON file ({e})")
        program = path.stem
        contexts[program] = doc.get("context", {})
        for entry in doc.get("benchmarks", []):
            if entry.get("run_type", "iteration") != "iteration":
                continue  # aggregates of --benchmark_repetitions: the runs themselves are listed
            benchmark, resolution, method = split_name(entry.get("run_name", entry["name"]))
            if entry.get("error_occurred"):
                ms, counters = None, "error: " + entry.get("error_message", "")
            else:
                ms = entry["real_time"] * TO_MS[entry.get("time_unit", "ns")]
                counters = counters_text(entry)
            rows.append((program, benchmark, resolution, method, ms, entry.get("iterations", 0),
                         counters))
    return rows, contexts


def sort_key(row):
    program, benchmark, resolution, method = row[:4]
    p = PROGRAM_ORDER.index(program) if program in PROGRAM_ORDER else len(PROGRAM_ORDER)
    m = METHODS.index(method) if method in METHODS else -1
    return (p, program, benchmark, resolution or 0, m)


def table(rows, contexts):
    lines = []
    for program in sorted(contexts, key=lambda p: sort_key((p, "", 0, None))):
        c = contexts[program]
        load_avg = ", ".join(f"{x:.2f}" for x in c.get("load_avg", []))
        lines.append(f"- {program}: {c.get('date', '?')}, {c.get('num_cpus', '?')} CPUs at "
                     f"{c.get('mhz_per_cpu', '?')} MHz, load average {load_avg or '?'}")
    lines.append("")
    lines.append("| program | benchmark | res | method | ms/iter | iters | counters |")
    lines.append("| --- | --- | ---: | --- | ---: | ---: | --- |")
    for program, benchmark, resolution, method, ms, iterations, counters in sorted(rows,
                                                                                   key=sort_key):
        ms_text = "-" if ms is None else milliseconds(ms)
        lines.append(f"| {program} | {benchmark} | {resolution or '-'} | {method or '-'} | "
                     f"{ms_text} | {iterations} | {counters} |")
    return "\n".join(lines) + "\n"


def roofline_tables(directory):
    """Markdown roofline tables of bench_roofline.json in `directory` ("" when absent)."""
    path = pathlib.Path(directory) / "bench_roofline.json"
    if not path.exists():
        return ""
    doc = json.loads(path.read_text(), object_pairs_hook=keep_repeated_keys)
    load_avg = ", ".join(f"{x:.2f}" for x in doc.get("context", {}).get("load_avg", []))
    lines = []
    for entry in doc.get("benchmarks", []):
        if not entry["name"].startswith("BM_Roofline") or entry.get("error_occurred"):
            continue
        args = [t for t in entry.get("run_name", entry["name"]).split("/") if t.isdigit()]
        cells, threads = (args + ["?", "?"])[:2]
        phases = sorted((k[len("ms_"):] for k in entry if k.startswith("ms_")),
                        key=lambda p: -entry["ms_" + p])
        lines.append(f"Roofline, basin_dam NB-FLIP {cells}^3, {threads} thread(s): triad "
                     f"{entry['triad_gbps']:.1f} GB/s in the same run, load average "
                     f"{load_avg or '?'}, {number(entry.get('particles', 0))} particles")
        lines.append("")
        lines.append("| phase | ms/substep | MB/substep (model) | GB/s | % of triad |")
        lines.append("| --- | ---: | ---: | ---: | ---: |")
        for p in phases:
            lines.append(f"| {p} | {milliseconds(entry['ms_' + p])} | {entry['mb_' + p]:.1f} | "
                         f"{entry['gbps_' + p]:.2f} | {entry['triad_pct_' + p]:.1f} |")
        lines.append("")
    return "\n".join(lines)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("directory", help="directory of Google Benchmark JSON files")
    parser.add_argument("--write", metavar="FILE", help="also write the table to FILE")
    args = parser.parse_args()
    rows, contexts = load(args.directory)
    if not rows:
        print(f"{args.directory}: no benchmark results", file=sys.stderr)
        return 1
    text = table(rows, contexts)
    roofline = roofline_tables(args.directory)
    if roofline:
        text += "\n" + roofline
    sys.stdout.write(text)
    if args.write:
        pathlib.Path(args.write).write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
