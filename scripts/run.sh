#!/usr/bin/env bash
# One entry point for the README's two commands:
#   scripts/run.sh demo   install what is missing, build, run `calibench demo`
#   scripts/run.sh test   install what is missing, build, run the test suite (ctest)
# Extra arguments after the verb go to `calibench demo` or to ctest.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$here"
verb="${1:-}"
shift || true

bash scripts/install-deps.sh

BUILD_DIR="${CALIBENCH_BUILD_DIR:-$here/build}"
JOBS="${CALIBENCH_JOBS:-$(nproc)}"
if [ ! -f "$BUILD_DIR/CMakeCache.txt" ]; then
  cmake -S "$here" -B "$BUILD_DIR" -G Ninja -DCMAKE_BUILD_TYPE="${CMAKE_BUILD_TYPE:-Release}"
fi

case "$verb" in
  demo)
    cmake --build "$BUILD_DIR" -j "$JOBS" --target calibench
    exec "$BUILD_DIR/bin/calibench" demo "$@"
    ;;
  test)
    cmake --build "$BUILD_DIR" -j "$JOBS"
    # Long tests (training, big sweeps) carry the label "long": run them with
    #   ctest --test-dir build -L long
    exec ctest --test-dir "$BUILD_DIR" -LE long --output-on-failure -j "$JOBS" "$@"
    ;;
  build)
    exec cmake --build "$BUILD_DIR" -j "$JOBS"
    ;;
  *)
    echo "usage: scripts/run.sh demo|test|build [args...]" >&2
    exit 2
    ;;
esac
