#!/usr/bin/env python3
"""How long the tracker holds every joint from a perfect start (issue 7 item 2:
why corrections do not stick): for every --every-th frame k of a clip of
tools/track_report.sh, seeds `vbhas track` with the truth's pixels on frame k
and counts the frames from k until some visible joint is over --px px off.
Prints `k:frames` per seed and the median.

    tools/track_report.sh 131_03 && tools/track_survival.py /tmp/track-report/131_03
"""
import argparse, json, math, os, statistics, subprocess, tempfile

ap = argparse.ArgumentParser()
ap.add_argument("clip", help="a clip folder of tools/track_report.sh")
ap.add_argument("--vbhas", default=os.environ.get("VBHAS", "target/release/vbhas"))
ap.add_argument("--every", type=int, default=20)
ap.add_argument("--px", type=float, default=10.0)
ap.add_argument("--params", help="tracker parameters (JSON) for vbhas track --params")
a = ap.parse_args()
truth = json.load(open(f"{a.clip}/truth0.track2d.json"))
cam = truth["cameras"][0]
tf, names, (w, h) = cam["frames"], truth["joints"], cam["image_size"]
tmp = tempfile.mkdtemp()
out = []
for k in range(0, len(tf) - 1, a.every):
    joints = {n: [min(max(p[0], -0.5), w - 0.5), min(max(p[1], -0.5), h - 0.5)]
              for n, p in zip(names, tf[k]["px"])}
    json.dump({"vbhas": "labels", "version": 1, "image_size": [w, h], "frame": k,
               "joints": joints}, open(f"{tmp}/labels.json", "w"))
    subprocess.run([a.vbhas, "-q", "track", f"{a.clip}/frames", "--labels",
                    f"{tmp}/labels.json", "-o", f"{tmp}/t.json"]
                   + (["--params", a.params] if a.params else []), check=True)
    doc = json.load(open(f"{tmp}/t.json"))
    at = [doc["joints"].index(n) for n in names]
    rf = doc["cameras"][0]["frames"]
    held = len(tf) - k
    for f in range(k, len(tf)):
        if any(p and tf[f]["state"][j] == "ok"
               and (rf[f]["px"][at[j]] is None or math.dist(p, rf[f]["px"][at[j]]) > a.px)
               for j, p in enumerate(tf[f]["px"])):
            held = f - k
            break
    out.append((k, held))
print(" ".join(f"{k}:{n}" for k, n in out))
print(f"median {statistics.median(n for _, n in out)} frames")
