#!/bin/sh
# Build a libFuzzer target with clang (ASan + UBSan) and run it for SECONDS (default 600) on one core: fuzz_fmi
# (the default; FMI 2.0 and FMI 3.0 with arrays) or fuzz_fmi_scalar (FMI 2.0 and FMI 3.0 without arrays).
# Every crash input lands in fmu_src/fuzz/regressions/, which ctest replays (fuzz_regressions, and
# fuzz_regressions_scalar) from then on.
#   fmu_src/tools/run_fuzz.sh [SECONDS] [BUILD_DIR] [TARGET]
set -eu
SECONDS_TO_RUN=${1:-600}
here=$(cd "$(dirname "$0")/.." && pwd)
repo=$(cd "$here/.." && pwd)
build=${2:-${TMPDIR:-/tmp}/wallmo-build-fuzz}
target=${3:-fuzz_fmi}
python=${PYTHON:-$repo/.venv/bin/python}
cmake -S "$here" -B "$build" -DCMAKE_C_COMPILER=clang -DCMAKE_BUILD_TYPE=RelWithDebInfo -DWALLMO_FUZZ=ON \
      -DWALLMO_TESTS=OFF -DPython3_EXECUTABLE="$python" >/dev/null
cmake --build "$build" --target "$target" >/dev/null
corpus="$build/corpus-$target"
mkdir -p "$corpus" "$here/fuzz/regressions"
cp -n "$here"/fuzz/seeds/* "$corpus"/ 2>/dev/null || true
# -jobs=1: one core; crash/leak/timeout inputs go straight into the regression folder.
cd "$build"
"$build/$target" -max_total_time="$SECONDS_TO_RUN" -jobs=1 -workers=1 -timeout=10 -rss_limit_mb=2048 \
    -max_len=4096 -print_final_stats=1 -artifact_prefix="$here/fuzz/regressions/" "$corpus" "$here/fuzz/seeds" \
    >"$build/$target.log" 2>&1 || true
tail -n 30 "$build/$target.log"
echo "crash inputs in $here/fuzz/regressions: $(ls "$here/fuzz/regressions" | wc -l)"
