#!/usr/bin/env python3
"""How many corrections bring a clip of tools/track_report.sh to PCK@10 >= 99 %
(issue 7 item 3): an oracle user who, each round, looks at the earliest frame
where some visible joint is more than 10 px off and corrects every joint
over 5 px there to its true pixel; then re-tracks. Stops at the target or
after --rounds rounds (250: the full clips of the report need 100 to 150),
and prints the corrections used.

    tools/track_report.sh && tools/track_corrections.py /tmp/track-report/131_01
"""
import argparse, json, math, os, subprocess, sys

ap = argparse.ArgumentParser()
ap.add_argument("clip", help="a clip folder of tools/track_report.sh")
ap.add_argument("--vbhas", default=os.environ.get("VBHAS", "target/release/vbhas"))
ap.add_argument("--rounds", type=int, default=250)
ap.add_argument("--target", type=float, default=0.99)
a = ap.parse_args()
d = a.clip
truth = json.load(open(f"{d}/truth0.track2d.json"))
tf = truth["cameras"][0]["frames"]
names = truth["joints"]
fixes = []

def run():
    cmd = [a.vbhas, "-q", "track", f"{d}/frames", "--labels", f"{d}/labels.json",
           "-o", f"{d}/fixed.track2d.json"]
    if fixes:
        json.dump({"vbhas": "corrections", "version": 1, "corrections": fixes},
                  open(f"{d}/fixes.json", "w"))
        cmd += ["--fix", f"{d}/fixes.json"]
    subprocess.run(cmd, check=True)
    e = subprocess.run([a.vbhas, "eval", "--truth", f"{d}/truth0.track2d.json",
                        f"{d}/fixed.track2d.json", "--visible-only", "--json"],
                       check=True, capture_output=True, text=True)
    return json.loads(e.stdout), json.load(open(f"{d}/fixed.track2d.json"))["cameras"][0]["frames"]

for r in range(a.rounds + 1):
    ev, rf = run()
    print(f"round {r}: {len(fixes)} corrections, pck10 {ev['pck10']:.4f}, mean {ev['mean_px']}",
          flush=True)
    if ev["pck10"] >= a.target or r == a.rounds:
        break
    bad = None
    for k, (t, o) in enumerate(zip(tf, rf)):
        errs = [(j, math.dist(p, q) if q else 1e9) for j, (p, q, s) in
                enumerate(zip(t["px"], o["px"], t["state"])) if p and s == "ok"]
        if any(e > 10 for _, e in errs):
            bad = (k, [j for j, e in errs if e > 5])
            break
    if bad is None:
        break
    k, js = bad
    done = {(f["frame"], f["joint"]) for f in fixes}
    w, h = truth["cameras"][0]["image_size"]
    for j in js:
        x, y = tf[k]["px"][j]
        if (k, names[j]) not in done and -0.5 <= x <= w - 0.5 and -0.5 <= y <= h - 0.5:
            fixes.append({"frame": k, "joint": names[j], "x": x, "y": y})
print(json.dumps({"clip": os.path.basename(d.rstrip("/")), "corrections": len(fixes),
                  "pck10": ev["pck10"], "mean_px": ev["mean_px"]}))
