#!/usr/bin/env bash
# One entry point for the README's two commands:
#   scripts/run.sh demo   install what is missing, build, run `calibench demo`
#   scripts/run.sh test   install what is missing, build, run the test suite (ctest)
#   scripts/run.sh sanitize [address|core|thread]
#                         the fast tests under ASan + UBSan (build-asan/, default), only
#                         calibench_core's tests and reader replays under ASan + UBSan (core:
#                         what CI runs after the suite), or the thread-pool tests under TSan
#                         (build-tsan/), halting at the first report (tests/fuzz/README.md
#                         "Sanitizers")
# Extra arguments after the verb go to `calibench demo` or to ctest.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$here"
verb="${1:-}"
shift || true

bash scripts/install-deps.sh

BUILD_DIR="${CALIBENCH_BUILD_DIR:-$here/build}"
JOBS="${CALIBENCH_JOBS:-$(nproc)}"
if [ "$verb" != sanitize ] && [ ! -f "$BUILD_DIR/CMakeCache.txt" ]; then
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
  sanitize)
    kind="${1:-address}"
    shift || true
    case "$kind" in
      address|core)
        SAN_DIR="${CALIBENCH_ASAN_BUILD_DIR:-$here/build-asan}"
        flags=address,undefined
        ;;
      thread)
        SAN_DIR="${CALIBENCH_TSAN_BUILD_DIR:-$here/build-tsan}"
        flags=thread
        ;;
      *)
        echo "usage: scripts/run.sh sanitize [address|core|thread] [ctest args...]" >&2
        exit 2
        ;;
    esac
    if [ ! -f "$SAN_DIR/CMakeCache.txt" ]; then
      # -O1 with line tables (-g1): reports keep file and line at a smaller build cost.
      cmake -S "$here" -B "$SAN_DIR" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
        -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g1" -DCMAKE_C_FLAGS_RELWITHDEBINFO="-O1 -g1" \
        -DCALIBENCH_SANITIZE="$flags" -DCALIBENCH_WERROR=OFF -DCALIBENCH_BUILD_BENCH=OFF
    fi
    export UBSAN_OPTIONS="halt_on_error=1:print_stacktrace=1${UBSAN_OPTIONS:+:$UBSAN_OPTIONS}"
    # detect_leaks=0: LibTorch, OpenCV and Embree keep process-lifetime allocations that
    # LeakSanitizer reports at exit; every other ASan check stays on.
    export ASAN_OPTIONS="halt_on_error=1:detect_leaks=0:detect_stack_use_after_return=0${ASAN_OPTIONS:+:$ASAN_OPTIONS}"
    if [ "$kind" = core ]; then
      # The readers users hand files to first (KITTI calibration, scans, side files) and the
      # rest of calibench_core: a few minutes, so CI runs it (the whole suite does not fit).
      cmake --build "$SAN_DIR" -j "$JOBS" --target test_core replay_kitti_calib replay_scan_bin \
        replay_side_files
      exec ctest --test-dir "$SAN_DIR" -L '^core$' --output-on-failure -j "$JOBS" "$@"
    elif [ "$kind" = address ]; then
      cmake --build "$SAN_DIR" -j "$JOBS"
      # Not under ASan: the Python tests (the interpreter would need libasan preloaded) and
      # the configure-only learning-stack check.
      exec ctest --test-dir "$SAN_DIR" -LE long -E '^(python\.|Build\.)' \
        --output-on-failure -j "$JOBS" "$@"
    else
      cmake --build "$SAN_DIR" -j "$JOBS" --target test_render test_learning test_validate
      # tests/tsan.supp: third-party code only (OpenCV, Embree, GDAL), not built with TSan. Embree builds its
      # BVHs on TBB's threads, neither instrumented, so TSan cannot see their synchronisation:
      # one Embree thread here (calibench's own threads still trace rays in parallel).
      export TSAN_OPTIONS="halt_on_error=1:second_deadlock_stack=1:suppressions=$here/tests/tsan.supp${TSAN_OPTIONS:+:$TSAN_OPTIONS}"
      export CALIBENCH_EMBREE_CONFIG="threads=1${CALIBENCH_EMBREE_CONFIG:+,$CALIBENCH_EMBREE_CONFIG}"
      # The binaries labelled `threads` (the sweep's trial pool, the generator's frame pool and
      # the renderer's rows and bands, the trainer's batch loader), every fast test of each.
      exec ctest --test-dir "$SAN_DIR" -L '^threads$' -LE long --output-on-failure -j "$JOBS" "$@"
    fi
    ;;
  *)
    echo "usage: scripts/run.sh demo|test|build|sanitize [args...]" >&2
    exit 2
    ;;
esac
