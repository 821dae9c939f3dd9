#!/usr/bin/env bash
# Regenerates the generated seeds of fuzz/corpus/ (names starting with "gen_"): images rendered by
# the synthetic generator with the image targets' small camera (fuzz_util.cc SmallCamera) and
# camera, link and targets files written by the tools. The hand-written seeds (edge cases, and
# regression inputs of fixed findings) are not touched. A maintainer's tool, not part of any test:
# run it after a change to the generator or the file formats, look at the diff, commit.
# Needs a normal build (scripts/setup.sh; BUILD_DIR, default build) and Debian's python3-opencv.
#   fuzz/make_corpus.sh
set -euo pipefail
cd "$(dirname "$0")/.."
B=${BUILD_DIR:-build}/bin
C=fuzz/corpus
PY=/usr/bin/python3
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT

mkdir -p $C/{camera_json,camera_opencv,cameramodel,board_yaml,gear_yaml,targets_json,link_json}
mkdir -p $C/camera_exports
mkdir -p $C/{board_detect,gear_detect,spheres_detect}
rm -f $C/*/gen_*

# SmallCamera(w, h) as camera.json; a fourth argument replaces its k3.
small_camera() {
  $PY - "$1" "$2" "$3" "${4:-0.045}" <<'EOF'
import json, sys
w, h, out, k3 = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3], float(sys.argv[4])
f = 1.25 * w
json.dump({"format": "circlemetry.camera/1", "image_size": [w, h], "lens_model": "opencv5",
           "K": [[f, 0, (w - 1) / 2], [0, f, (h - 1) / 2], [0, 0, 1]],
           "distortion": [-0.09, 0.07, -5e-4, -5e-4, k3]}, open(out, "w"), indent=1)
EOF
}
small_camera 320 240 "$T/cam320.json"
small_camera 160 120 "$T/cam160.json"

# Image conversions: PNG → binary PGM, JPEG with a restart marker every 8 blocks (a mutated byte
# then spoils one short stripe of the image, not all of it below), and a selector byte in front.
cat >"$T/convert.py" <<'EOF'
import sys, cv2
mode, src, dst = sys.argv[1], sys.argv[2], sys.argv[3]
prefix = bytes([int(sys.argv[4])]) if len(sys.argv) > 4 else b""
img = cv2.imread(src, cv2.IMREAD_UNCHANGED)
if mode == "png":
    ok, buf = cv2.imencode(".png", img, [cv2.IMWRITE_PNG_COMPRESSION, 9])
elif mode == "pgm":
    ok, buf = cv2.imencode(".pgm", img)
elif mode == "jpg":
    ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, 90,
                                         cv2.IMWRITE_JPEG_RST_INTERVAL, 8])
assert ok
open(dst, "wb").write(prefix + buf.tobytes())
EOF
conv() { $PY "$T/convert.py" "$@"; }

# Boards: the six of board_detect_fuzzer.cc, index = selector byte.
boards=(
  "symmetric_circles 4 5 dark_on_light" "asymmetric_circles 5 3 dark_on_light"
  "hexagonal_circles 5 3 dark_on_light" "symmetric_circles 4 5 light_on_dark"
  "asymmetric_circles 5 3 light_on_dark" "hexagonal_circles 5 3 light_on_dark"
)
for k in 0 1 2 3 4 5; do
  read -r pattern rows cols polarity <<<"${boards[$k]}"
  printf 'pattern: %s\nrows: %s\ncols: %s\nspacing_mm: 20.0\ndiameter_mm: 10.0\npolarity: %s\n' \
    "$pattern" "$rows" "$cols" "$polarity" >"$T/board$k.yaml"
  cp "$T/board$k.yaml" "$C/board_yaml/gen_board$k.yaml"
  name="${pattern%_circles}_${polarity%%_*}"
  $B/synth_board -q --camera "$T/cam320.json" --board "$T/board$k.yaml" --views 2 \
    --seed $((k + 1)) --max-tilt-deg 35 --out "$T/b$k"
  conv png "$T/b$k/view_0000.png" "$C/board_detect/gen_${k}_${name}_320x240.png" "$k"
  conv jpg "$T/b$k/view_0001.png" "$C/board_detect/gen_${k}_${name}_320x240.jpg" "$k"
  $B/synth_board -q --camera "$T/cam160.json" --board "$T/board$k.yaml" --views 1 \
    --seed $((k + 1)) --max-tilt-deg 30 --noise-dn 1 --out "$T/s$k"
  conv pgm "$T/s$k/view_0000.png" "$C/board_detect/gen_${k}_${name}_160x120.pgm" "$k"
done
# 16-bit: 12 significant bits, left-aligned.
$B/synth_board -q --camera "$T/cam320.json" --board "$T/board0.yaml" --views 1 --seed 7 \
  --bit-depth 12 --align left --out "$T/b16"
conv png "$T/b16/view_0000.png" "$C/board_detect/gen_0_symmetric_dark_320x240_12bit.png" 0

# Calibration files: a real calib_circles run on small views of board 0 (camera.json with
# uncertainty, views and provenance; OpenCV YAML and .cameramodel exports), and an XML copy.
$B/synth_board -q --camera "$T/cam320.json" --board "$T/board0.yaml" --views 12 --seed 11 \
  --noise-dn 1 --out "$T/calib"
# (run from $T by its bare name: the command line in its provenance then names no temporary path)
BIN=$(cd "$B" && pwd)
(cd "$T" && PATH="$BIN:$PATH" calib_circles -q --board board0.yaml --out calib.json calib)
cp "$T/calib.json" "$C/camera_json/gen_calib_circles.json"
cp "$T/calib/camera.json" "$C/camera_json/gen_synth_truth.json"
cp datasets/default/camera.json "$C/camera_json/gen_default.json"
cp "$T"/calib*.yml "$C/camera_opencv/gen_calib_circles.yml"
cp "$T"/calib*.cameramodel "$C/cameramodel/gen_calib_circles.cameramodel"
$PY - "$T"/calib*.yml "$C/camera_opencv/gen_calib_circles.xml" <<'EOF'
import sys, cv2
src = cv2.FileStorage(sys.argv[1], cv2.FILE_STORAGE_READ)
dst = cv2.FileStorage(sys.argv[2], cv2.FILE_STORAGE_WRITE)
for key in ("image_width", "image_height", "camera_matrix", "distortion_coefficients",
            "avg_reprojection_error", "lens_model"):
    node = src.getNode(key)
    if node.empty():
        continue
    dst.write(key, node.mat() if node.isMap() else
              (node.string() if node.isString() else
               (int(node.real()) if node.isInt() else node.real())))
dst.release()
EOF

# Camera exports (ROS camera_info, COLMAP cameras.txt, Kalibr camchain) of the calibrated camera,
# the default one and, for Kalibr (whose radtan has no k3) and COLMAP's OPENCV, SmallCamera with
# k3 = 0.
small_camera 320 240 "$T/radtan.json" 0
for cam in calib_circles default; do
  for to in ros colmap; do
    ext=$([ $to = colmap ] && echo txt || echo yaml)
    $B/convert_camera -q --to $to "$C/camera_json/gen_$cam.json" \
      "$C/camera_exports/gen_${cam}_$to.$ext"
  done
done
for to in ros colmap kalibr; do
  ext=$([ $to = colmap ] && echo txt || echo yaml)
  $B/convert_camera -q --to $to --name left "$T/radtan.json" \
    "$C/camera_exports/gen_radtan_$to.$ext"
done

# Gears: the small gear of gear_detect_fuzzer.cc, with three sphere targets.
cat >"$T/gear.yaml" <<'EOF'
addendum_diameter_mm: 100.0
teeth: 10
pressure_angle_deg: 20.0
face_width_mm: 10.0
boss_diameter_mm: 60.0
boss_height_mm: 5.0
targets:
  - {name: a, radius_mm: 12.7}
  - {name: b, radius_mm: 12.7}
  - {name: c, radius_mm: 6.35}
EOF
cp "$T/gear.yaml" "$C/gear_yaml/gen_small_gear.yaml"
cp datasets/default/gear.yaml "$C/gear_yaml/gen_default.yaml"
$B/synth_gear -q --camera "$T/cam320.json" --gear "$T/gear.yaml" --frames 3 --tilt-deg 6 \
  --distance-mm 200 --targets --seed 1 --out "$T/g"
for i in 0 1 2; do
  conv png "$T/g/frame_000$i.png" "$C/gear_detect/gen_frame$i.png"
done
conv jpg "$T/g/frame_0000.png" "$C/gear_detect/gen_frame0.jpg"
conv jpg "$T/g/frame_0001.png" "$C/gear_detect/gen_frame1.jpg"
$B/synth_gear -q --camera "$T/cam320.json" --gear "$T/gear.yaml" --frames 1 --tilt-deg 8 \
  --distance-mm 200 --seed 2 --bit-depth 12 --align left --out "$T/g16"
conv png "$T/g16/frame_0000.png" "$C/gear_detect/gen_frame_12bit.png"
$B/synth_gear -q --camera "$T/cam160.json" --gear "$T/gear.yaml" --frames 1 --tilt-deg 6 \
  --distance-mm 200 --seed 3 --out "$T/g160"
conv pgm "$T/g160/frame_0000.png" "$C/gear_detect/gen_frame_160x120.pgm"

conv png "$T/g/targets_0000.png" "$C/spheres_detect/gen_targets0.png"
conv jpg "$T/g/targets_0000.png" "$C/spheres_detect/gen_targets0.jpg"
conv png "$T/g/targets_0001.png" "$C/spheres_detect/gen_targets1.png"
$B/synth_gear -q --camera "$T/cam160.json" --gear "$T/gear.yaml" --frames 1 --tilt-deg 6 \
  --distance-mm 200 --targets --seed 1 --out "$T/t160"
conv pgm "$T/t160/targets_0000.png" "$C/spheres_detect/gen_targets_160x120.pgm"

cp "$T/g/targets_0000.json" "$C/targets_json/gen_synth_gear.json"
$B/link_tracker -q --camera "$T/cam320.json" --targets "$T/g/targets_0000.json" \
  --out "$T/link.json" "$T/g/targets_0000.png"
cp "$T/link.json" "$C/link_json/gen_link_tracker.json"

echo "make_corpus: wrote $(ls $C/*/gen_* | wc -l) seeds; SmallGearTargets() (fuzz_util.cc) must be:"
$PY - "$T/g/targets_0000.json" <<'EOF'
import json, sys
for t in json.load(open(sys.argv[1]))["targets"]:
    x, y, z = t["tracker_mm"]
    print(f'    {{"{t["name"]}", {t["radius_mm"]!r}, {{{x!r}, {y!r}, {z!r}}}}},')
EOF
