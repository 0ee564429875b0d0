#!/usr/bin/env bash
# The accuracy report of `vbhas track` (issue 7 item 3): real CMU clips from
# fixtures/, rendered at 30 fps, 640x480, natural look on a cluttered
# background with sensor noise 2, a camera at chest height that stands
# back (--follow root) until the whole path is in view; first-frame labels
# are the render's truth plus up to 2 px of seeded noise; no corrections.
# Prints one row per clip (vbhas eval --visible-only: mean px, PCK@10,
# swaps, lost) and keeps everything under $OUT (default /tmp/track-report).
#
#   cargo build --release -p vbhas-cli && tools/track_report.sh
#   VBHAS=path/to/vbhas OUT=/tmp/r tools/track_report.sh 131_01   # one clip
#   TRACK_ARGS="--params p.json" tools/track_report.sh             # other settings
#   JITTER=8 tools/track_report.sh        # another label jitter seed (default 7)
#   REUSE=1 tools/track_report.sh         # keep the renders already under $OUT
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
VBHAS="${VBHAS:-${CARGO_TARGET_DIR:-$ROOT/target}/release/vbhas}"
OUT="${OUT:-/tmp/track-report}"
JITTER="${JITTER:-7}"
FX="$ROOT/fixtures"
mkdir -p "$OUT"

# name | motion | extra motion flags | frames (after --fps 30) | camera eye z (m)
CLIPS=(
  "131_01|$FX/cmu-misc/131_01.bvh||0:|4"
  "131_03|$FX/cmu-misc/131_03.bvh||0:|4"
  "01_01|$FX/cmu-misc/01_01.bvh||0:|5"
  "86_01|$FX/cmu86/86_01.amc|--asf $FX/cmu86/86.asf|400:1000|4"
)

jitter() { # truth.track2d.json labels.json seed: frame 0 + noise in a 2 px disc
  python3 - "$1" "$2" "$3" <<'PY'
import json, math, random, sys
truth, out, seed = sys.argv[1], sys.argv[2], int(sys.argv[3])
t = json.load(open(truth))
cam = t["cameras"][0]
w, h = cam["image_size"]
rng = random.Random(seed)
joints = {}
for name, p in zip(t["joints"], cam["frames"][0]["px"]):
    r, a = 2.0 * math.sqrt(rng.random()), 2.0 * math.pi * rng.random()
    x = min(max(p[0] + r * math.cos(a), -0.5), w - 0.5)
    y = min(max(p[1] + r * math.sin(a), -0.5), h - 0.5)
    joints[name] = [x, y]
json.dump({"vbhas": "labels", "version": 1, "image_size": [w, h],
           "frame": t.get("first_frame", 0), "joints": joints}, open(out, "w"), indent=1)
PY
}

printf "%-8s %7s %9s %8s %8s %6s %6s %5s %8s\n" clip frames mean_px median_px pck10 pck5 swaps lost fps
for spec in "${CLIPS[@]}"; do
  IFS='|' read -r name motion extra frames eye <<<"$spec"
  if [[ $# -gt 0 && " $* " != *" $name "* ]]; then continue; fi
  d="$OUT/$name"
  # Rendering is most of the report's time; REUSE=1 tracks a render already
  # there again (`vbhas render` puts its folder in place only when done).
  if [[ "${REUSE:-0}" != 1 || ! -f "$d/frames/truth.track2d.json" ]]; then
    rm -rf "$d" && mkdir -p "$d"
    if [[ -n "$extra" ]]; then # AMC + ASF: one BVH for camera and render alike
      # shellcheck disable=SC2086
      "$VBHAS" -q convert "$motion" $extra -o "$d/motion.bvh"
      motion="$d/motion.bvh" extra=""
    fi
    # shellcheck disable=SC2086
    "$VBHAS" -q camera --fov-deg 50 --size 640x480 --eye "0,1.3,$eye" --look-at 0,1.1,0 \
      --follow root "$motion" $extra -o "$d/cam.json"
    # shellcheck disable=SC2086
    "$VBHAS" -q render "$motion" $extra --camera "$d/cam.json" --out "$d/frames" --fps 30 \
      --frames "$frames" --look natural --background clutter --noise 2 --seed 1
  fi
  jitter "$d/frames/truth.track2d.json" "$d/labels.json" "$JITTER"
  # The first frame of a range is its own frame 0 in the folder.
  python3 - "$d/labels.json" <<'PY'
import json, sys
l = json.load(open(sys.argv[1])); l["frame"] = 0; json.dump(l, open(sys.argv[1], "w"), indent=1)
PY
  python3 - "$d/frames/truth.track2d.json" "$d/truth0.track2d.json" <<'PY'
import json, sys
t = json.load(open(sys.argv[1])); t["first_frame"] = 0; json.dump(t, open(sys.argv[2], "w"))
PY
  start=$(date +%s.%N)
  # shellcheck disable=SC2086
  "$VBHAS" -q track "$d/frames" --labels "$d/labels.json" -o "$d/track.track2d.json" \
    --report --json ${TRACK_ARGS:-} > "$d/report.json"
  end=$(date +%s.%N)
  n=$(ls "$d/frames"/*.png | wc -l)
  "$VBHAS" eval --truth "$d/truth0.track2d.json" "$d/track.track2d.json" --visible-only --json \
    > "$d/eval.json"
  jq -r --arg name "$name" --arg n "$n" --arg fps "$(echo "$n / ($end - $start)" | bc -l)" \
    '[$name, $n, (.mean_px|tostring|.[0:6]), (.median_px|tostring|.[0:6]),
      (.pck10|tostring|.[0:6]), (.pck5|tostring|.[0:6]), (.swaps|tostring),
      (.lost_frames|tostring), ($fps|.[0:6])] | @tsv' "$d/eval.json" |
    awk -F'\t' '{printf "%-8s %7s %9s %8s %8s %6s %6s %5s %8s\n", $1,$2,$3,$4,$5,$6,$7,$8,$9}'
done
