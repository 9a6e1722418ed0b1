#!/usr/bin/env bash
# The installed package as a user meets it: `cmake --install` into a fresh prefix, the example
# consumer (examples/track_video) configured with find_package(srslam) and built with the
# compiler's default flags, run on a rendered video; and the installed Python module imported
# from the prefix alone.
#   test_install.sh BUILD_DIR SOURCE_DIR SRSLAM_BINARY PYTHON3
set -euo pipefail
BUILD=$1 SOURCE=$2 SRSLAM=$3 PYTHON=$4
WORK=$(mktemp -d)
trap 'rm -rf "$WORK"' EXIT
PREFIX=$WORK/prefix

cmake --install "$BUILD" --prefix "$PREFIX" > "$WORK/install.log"
for f in include/srslam/system.hpp lib/cmake/srslam/srslamConfig.cmake lib/cmake/srslam/srslamConfigVersion.cmake bin/srslam; do
  [[ -e $PREFIX/$f ]] || { echo "not installed: $f" >&2; exit 1; }
done
ls "$PREFIX"/lib/libsrslam.so* > /dev/null || ls "$PREFIX"/lib/*/libsrslam.so* > /dev/null

# A consumer with none of the library's flags (no -march=native, no include path of ours).
cmake -S "$SOURCE/examples/track_video" -B "$WORK/consumer" -DCMAKE_BUILD_TYPE=Release \
  -DCMAKE_PREFIX_PATH="$PREFIX" > "$WORK/configure.log" || { cat "$WORK/configure.log" >&2; exit 1; }
cmake --build "$WORK/consumer" > "$WORK/build.log" || { cat "$WORK/build.log" >&2; exit 1; }
if grep -q -- "-march=native" "$WORK/consumer/CMakeFiles/track_video.dir/flags.make"; then
  echo "the consumer inherited -march=native" >&2; exit 1
fi

"$SRSLAM" simulate --scenario loop --render --frames 200 --seed 4 --procedural-textures --out "$WORK/data" > /dev/null
"$WORK/consumer/track_video" "$WORK/data/video.mp4" "$WORK/data/calib.yaml" "$WORK/out" | tee "$WORK/consumer.out"
read -r _ frames _ tracked _ < "$WORK/consumer.out"
[[ $frames == 200 ]] || { echo "consumer saw $frames frames, not 200" >&2; exit 1; }
(( tracked >= 194 )) || { echo "consumer tracked $tracked of 200 frames (< 97 %)" >&2; exit 1; }
[[ $(grep -vc '^#' "$WORK/out/trajectory.txt") -ge 194 ]] || { echo "trajectory.txt is short" >&2; exit 1; }
"$PYTHON" -c 'import json,sys; s=json.load(open(sys.argv[1])); sys.exit(0 if s["completed"] and s["frames"]==200 else 1)' \
  "$WORK/out/summary.json"

# The Python module from the prefix alone (its RPATH finds the installed libsrslam).
MODULE_DIR=$(dirname "$(find "$PREFIX" -name 'srslam.cpython-*.so' | head -1)")
[[ -n $MODULE_DIR && $MODULE_DIR != . ]] || { echo "the Python module was not installed" >&2; exit 1; }
env -i PATH=/usr/bin:/bin PYTHONPATH="$MODULE_DIR" "$PYTHON" -c "
import srslam, numpy as np
s = srslam.System('$WORK/data/calib.yaml')
r = s.track(np.zeros((480, 640), dtype=np.uint8), 0.0)
print('installed module:', srslam.__file__, r)
"
echo "install: ok ($PREFIX)"
