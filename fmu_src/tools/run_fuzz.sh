#!/bin/sh
# Build the libFuzzer target with clang (ASan + UBSan) and run it for SECONDS (default 600) on one core.
# Every crash input lands in fmu_src/fuzz/regressions/, which ctest replays (fuzz_regressions) from then on.
#   fmu_src/tools/run_fuzz.sh [SECONDS] [BUILD_DIR]
set -eu
SECONDS_TO_RUN=${1:-600}
here=$(cd "$(dirname "$0")/.." && pwd)
repo=$(cd "$here/.." && pwd)
build=${2:-${TMPDIR:-/tmp}/wallmo-build-fuzz}
python=${PYTHON:-$repo/.venv/bin/python}
cmake -S "$here" -B "$build" -DCMAKE_C_COMPILER=clang -DCMAKE_BUILD_TYPE=RelWithDebInfo -DWALLMO_FUZZ=ON \
      -DWALLMO_TESTS=OFF -DPython3_EXECUTABLE="$python" >/dev/null
cmake --build "$build" --target fuzz_fmi >/dev/null
corpus="$build/corpus"
mkdir -p "$corpus" "$here/fuzz/regressions"
cp -n "$here"/fuzz/seeds/* "$corpus"/ 2>/dev/null || true
# -jobs=1: one core; crash/leak/timeout inputs go straight into the regression folder.
cd "$build"
"$build/fuzz_fmi" -max_total_time="$SECONDS_TO_RUN" -jobs=1 -workers=1 -timeout=10 -rss_limit_mb=2048 \
    -max_len=4096 -print_final_stats=1 -artifact_prefix="$here/fuzz/regressions/" "$corpus" "$here/fuzz/seeds" \
    >"$build/fuzz.log" 2>&1 || true
tail -n 30 "$build/fuzz.log"
echo "crash inputs in $here/fuzz/regressions: $(ls "$here/fuzz/regressions" | wc -l)"
