#!/usr/bin/env python3
"""Interleaved frame-time pairs of marcher settings against relief (issue 10).

    scripts/zones-bench.py BUNDLE [--pairs 5] [--angle 0] [--frames 10]
        [--size 512x512] [--samples 75] [--refine 2] [--mapview PATH]
        SETTING...

Each SETTING is a quoted group of mapview flags, e.g. "--method zones --skips 0".
Per round, relief and then every SETTING is run once (`--backend gpu --frames N`,
the median frame time mapview prints); the ratio SETTING/relief is taken within
the round, and the medians over the rounds are printed, with the CPU's mean
fetches per pixel (`--backend cpu`, 256x256, once per setting).
"""
import argparse, re, statistics, subprocess, sys

def run(mv, bundle, flags, common, backend, size, frames):
    cmd = [mv, bundle, "-o", "/tmp/zones-bench.png", "--backend", backend, "--size", size] + common + flags
    if frames:
        cmd += ["--frames", str(frames)]
    out = subprocess.run(cmd, capture_output=True, text=True)
    text = out.stdout + out.stderr
    if out.returncode != 0:
        sys.exit(f"{' '.join(cmd)} failed:\n{text}")
    ms = re.search(r"median ([0-9.]+) ms", text)
    fe = re.search(r"mean fetches ([0-9.]+) height \+ ([0-9.]+) zone", text)
    return (float(ms.group(1)) if ms else None, (float(fe.group(1)), float(fe.group(2))))

def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("bundle")
    ap.add_argument("settings", nargs="+")
    ap.add_argument("--pairs", type=int, default=5)
    ap.add_argument("--angle", default="0")
    ap.add_argument("--frames", type=int, default=10)
    ap.add_argument("--size", default="512x512")
    ap.add_argument("--samples", default="75")
    ap.add_argument("--refine", default="2")
    ap.add_argument("--mapview", default="target/release/mapview")
    a = ap.parse_args()
    common = ["--angle", a.angle, "--samples", a.samples, "--refine", a.refine]
    base = ["--method", "relief"]
    settings = [s.split() for s in a.settings]
    fetches = {}
    for s in [base] + settings:
        _, f = run(a.mapview, a.bundle, s, common, "cpu", "256x256", None)
        fetches[" ".join(s)] = f
    times = {" ".join(s): [] for s in [base] + settings}
    ratios = {" ".join(s): [] for s in settings}
    for _ in range(a.pairs):
        t0, _ = run(a.mapview, a.bundle, base, common, "gpu", a.size, a.frames)
        times[" ".join(base)].append(t0)
        for s in settings:
            t, _ = run(a.mapview, a.bundle, s, common, "gpu", a.size, a.frames)
            times[" ".join(s)].append(t)
            ratios[" ".join(s)].append(t / t0)
    rf = sum(fetches[" ".join(base)])
    print(f"# {a.bundle} angle {a.angle} samples {a.samples} refine {a.refine}, {a.pairs} rounds")
    print("| setting | height+zone fetches/px (cpu 256²) | fetch ratio | median ms | median time ratio (range) |")
    print("|---|---|---|---|---|")
    for s in [base] + settings:
        k = " ".join(s)
        h, z = fetches[k]
        r = ratios.get(k)
        rs = f"{statistics.median(r):.3f} ({min(r):.2f}–{max(r):.2f})" if r else "1"
        print(f"| {k} | {h:.2f}+{z:.2f} | {(h+z)/rf:.3f} | {statistics.median(times[k]):.1f} | {rs} |")

if __name__ == "__main__":
    main()
