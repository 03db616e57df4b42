#!/usr/bin/env bash
# Installs the build into a fresh prefix, builds tests/consumer against it with find_package(pixood), and runs
# the consumer on a random model written by the installed CLI. Usage: consumer_test.sh BUILD_DIR WORK_DIR
set -euo pipefail
build=$1
work=$2
src=$(cd "$(dirname "$0")" && pwd)
rm -rf "$work"
mkdir -p "$work"
cmake --install "$build" --prefix "$work/prefix" > "$work/install.log"
test -f "$work/prefix/lib/cmake/pixood/pixoodConfig.cmake"
test -f "$work/prefix/include/pixood/model.h"
# The installed CLI runs from its prefix (RPATH $ORIGIN/../lib).
"$work/prefix/bin/pixood" random-model --arch dinov2_vits14 --depth 1 --classes 3 --prototypes 4 --size 112 \
  --out "$work/m.pixood" > /dev/null
cmake -S "$src" -B "$work/consumer" -G Ninja -DCMAKE_PREFIX_PATH="$work/prefix" > "$work/configure.log"
cmake --build "$work/consumer" > "$work/build.log"
"$work/consumer/consumer" "$work/m.pixood"
