#!/usr/bin/env bash
# The main job on bundled default data: set up, render the default data with the synthetic
# generator, calibrate (ours vs Zhang vs mrcal), link the tracker, measure the gear frames.
# Outputs in out/default/. Specs in datasets/default/.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
BIN=${BUILD_DIR:-build}/bin
D=datasets/default
OUT=out/default
rm -rf "$OUT" && mkdir -p "$OUT"

echo "== 1. render board views (truth camera: $D/camera.json)"
"$BIN"/synth_board --camera "$D/camera.json" --board "$D/board.yaml" --views 20 --seed 1 \
  --noise-dn 1 --out "$OUT/boards"

echo "== 2. calibrate: iterate (ours) vs zhang vs mrcal"
/usr/bin/python3 -c 'import json,sys; K=json.load(open(sys.argv[1]))["K"]; print(f"truth: fx {K[0][0]} fy {K[1][1]} cx {K[0][2]} cy {K[1][2]}")' "$D/camera.json"
"$BIN"/calib_circles --board "$D/board.yaml" --iterate --compare zhang,mrcal \
  --out "$OUT/camera.json" --report "$OUT/calib_report.json" --report-html "$OUT/report" \
  "$OUT/boards"

echo "== 3. render gear frames and tracker targets"
"$BIN"/synth_gear --camera "$D/camera.json" --gear "$D/gear.yaml" --frames 3 --seed 1 \
  --tilt-deg 10 --noise-dn 1 --targets --out "$OUT/gears"

echo "== 4. link the laser tracker"
"$BIN"/link_tracker --camera "$OUT/camera.json" --targets "$OUT/gears/targets.json" \
  --out "$OUT/link.json" "$OUT/gears/targets_0000.png"

echo "== 5. measure the gear"
"$BIN"/measure_gear --camera "$OUT/camera.json" --gear "$D/gear.yaml" --link "$OUT/link.json" \
  --out "$OUT/results.jsonl" --overlay "$OUT/overlay" "$OUT"/gears/frame_*.png

echo "== 6. measured vs truth"
/usr/bin/python3 scripts/compare_truth.py "$OUT/results.jsonl" "$OUT/gears/truth.json"
