#!/usr/bin/env python3
"""`inertiad replay` against `cantools decode` on the same long log, side by side.

Simulates a drive of at least --frames frames (the replay benchmark's drive,
benches/data/ten_minute_drive.toml, stretched to the length needed:
configuration D, suspension and acceleration at 100 Hz, vehicle status at
10 Hz), then runs, alternately and --runs times each, with standard output
to /dev/null:

- `inertiad replay -q -o OUT.log LOG`: everything replay does (reading,
  decoding, supervision, the estimator's update every 100 ms, encoding and
  writing the VIPE_* frames);
- `python3 -m cantools decode dbc/reference_vehicle.dbc < LOG`: cantools'
  decode alone, of the same frames.

Each run's CPU time (user + system of the finished child, from the kernel's
accounting) and wall time are measured. replay reads the log in a thread of
its own (and decodes and E2E-verifies the frames there), writes the -o log
in a third, while the gateway and the estimator run in the main thread, and
says each thread's CPU time at debug level
(INERTIAD_LOG=inertiad::shell::replay=debug): on two idle cores it takes
about as long as the longest of them, or half its CPU time if that is more;
both are printed. Prints the medians and the ratios per frame as Markdown
(the figures in docs/performance.md come from it). On a shared machine the
wall times carry the other processes' load; the CPU times do not.

Usage:
  python3 tools/bench_replay.py [--frames 1300000] [--runs 3]
      [--inertiad target/release/inertiad] [--before OTHER_INERTIAD]

--before times a second build's replay too (say the main branch's binary
before a change), in the same alternation, so that a change's effect is
measured under the same load; its outputs must be the same bytes, which
is checked.

Needs cantools (tools/install-test-deps.sh) and a release build.
"""

import argparse
import os
import re
import resource
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
DBC = os.path.join(ROOT, "dbc", "reference_vehicle.dbc")
DRIVE = os.path.join(ROOT, "benches", "data", "ten_minute_drive.toml")
# Frames a second of the drive: 100 + 100 + 10 Hz, and a margin.
FRAMES_PER_S = 210


def run(cmd, stdin_path=None):
    """CPU and wall time of one run, and the longer thread's CPU time where
    the command says it (replay's debug line), else the CPU time."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.monotonic()
    stdin = open(stdin_path, "rb") if stdin_path else subprocess.DEVNULL
    env = dict(os.environ, INERTIAD_LOG="inertiad::shell::replay=debug", NO_COLOR="1")
    try:
        done = subprocess.run(cmd, stdin=stdin, stdout=subprocess.DEVNULL,
                              stderr=subprocess.PIPE, check=True, env=env, text=True)
    finally:
        if stdin_path:
            stdin.close()
    wall = time.monotonic() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    text = re.sub(r"\x1b\[[0-9;]*m", "", done.stderr)
    threads = [float(x) for x in
               re.findall(r"(?:reader|gateway|writer)_cpu_s\S*?=\S*?([0-9.]+)", text)]
    longest = max(threads) if threads else cpu
    # Three threads on two cores: no faster than the longest, nor than
    # half the CPU time.
    return cpu, wall, longest, max(longest, cpu / 2)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=1_300_000)
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--inertiad", default=os.path.join(ROOT, "target", "release", "inertiad"))
    ap.add_argument("--before", help="another inertiad binary to time beside it")
    args = ap.parse_args()
    try:
        import cantools
    except ImportError:
        print("bench_replay.py: the Python package 'cantools' is not installed "
              "(tools/install-test-deps.sh)", file=sys.stderr)
        sys.exit(2)
    with tempfile.TemporaryDirectory(prefix="bench-replay-") as tmp:
        scenario = os.path.join(tmp, "drive.toml")
        # Never shorter than the drive's own speed profile (600 s).
        duration = max(args.frames / FRAMES_PER_S + 10, 600)
        text = open(DRIVE).read()
        text, n = re.subn(r"(?m)^duration_s = [0-9.]+$", f"duration_s = {duration:.1f}", text, 1)
        assert n == 1, "benches/data/ten_minute_drive.toml has no duration_s line"
        open(scenario, "w").write(text)
        log = os.path.join(tmp, "drive.log")
        out = subprocess.run([args.inertiad, "simulate", "--scenario", scenario, "-o", log,
                              "--truth", os.path.join(tmp, "truth.json")],
                             check=True, capture_output=True, text=True)
        frames = int(re.search(r"(\d+) frames", out.stderr + out.stdout).group(1))
        assert frames >= args.frames, (frames, args.frames)
        cases = {
            "inertiad replay -q -o out.log": ([args.inertiad, "replay", "-q", "-o",
                                               os.path.join(tmp, "out.log"), log], None),
            "cantools decode": ([sys.executable, "-m", "cantools", "decode", DBC], log),
        }
        if args.before:
            cases["inertiad replay -q -o out.log, before"] = (
                [args.before, "replay", "-q", "-o", os.path.join(tmp, "before.log"), log], None)
        times = {name: [] for name in cases}
        for _ in range(args.runs):
            for name, (cmd, stdin) in cases.items():
                times[name].append(run(cmd, stdin))
        size = os.path.getsize(log)
        if args.before:
            with open(os.path.join(tmp, "out.log"), "rb") as a, \
                    open(os.path.join(tmp, "before.log"), "rb") as b:
                assert a.read() == b.read(), "the two builds wrote different logs"
    load = os.getloadavg()[0]
    print(f"{frames} frames ({size / 1e6:.0f} MB), {args.runs} runs each, alternating; "
          f"cantools {cantools.__version__}, Python {sys.version.split()[0]}; "
          f"load average {load:.1f} at the end, on {os.cpu_count()} cores\n")
    print("| command | median CPU s | longest thread's CPU s | on two idle cores s "
          "| median wall s | CPU ns per frame |")
    print("|---|---:|---:|---:|---:|---:|")
    med = {}
    for name, runs in times.items():
        cpu, wall, longest, two = (statistics.median(r[k] for r in runs) for k in range(4))
        med[name] = (cpu, wall, longest, two)
        print(f"| `{name}` | {cpu:.3f} | {longest:.3f} | {two:.3f} | {wall:.3f} | "
              f"{cpu / frames * 1e9:.0f} |")
    ours, theirs = med["inertiad replay -q -o out.log"], med["cantools decode"]
    print()
    print(f"- CPU time per frame: replay 1/{theirs[0] / ours[0]:.0f} of cantools' decode")
    print(f"- replay's longest thread against cantools' CPU time: 1/{theirs[0] / ours[2]:.0f}")
    print(f"- replay's time on two idle cores (the longest thread, or half its CPU time "
          f"if more) against cantools' CPU time: 1/{theirs[0] / ours[3]:.0f}")
    print(f"- wall time on this machine as loaded: 1/{theirs[1] / ours[1]:.0f}")
    if args.before:
        old = med["inertiad replay -q -o out.log, before"]
        print(f"- before: CPU 1/{theirs[0] / old[0]:.0f}, longest thread "
              f"1/{theirs[0] / old[2]:.0f}, two cores 1/{theirs[0] / old[3]:.0f}; "
              f"now/before: CPU {ours[0] / old[0]:.2f}, longest thread {ours[2] / old[2]:.2f}, "
              f"two cores {ours[3] / old[3]:.2f}")


if __name__ == "__main__":
    main()
