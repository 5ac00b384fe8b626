#!/bin/sh
# Build the C tests without sanitizers and run them under valgrind memcheck: 0 errors and no leak after
# fmi2FreeInstance / fmi3FreeInstance (closed-loop PD co-simulation through both layers, CS and ME, and the
# bad-call and parameter-range tests), the FMI 3.0 ones also on the layer without arrays (NAME_scalar).
#   fmu_src/tools/run_valgrind.sh [BUILD_DIR]
set -eu
here=$(cd "$(dirname "$0")/.." && pwd)
repo=$(cd "$here/.." && pwd)
build=${1:-${TMPDIR:-/tmp}/wallmo-build-valgrind}
cmake -S "$here" -B "$build" -DCMAKE_BUILD_TYPE=Debug -DPython3_EXECUTABLE="${PYTHON:-$repo/.venv/bin/python}" >/dev/null
tests="test_closed_loop test_fmi2_calls test_fmi3_calls test_threads test_ranges"
tests="$tests test_closed_loop_scalar test_fmi3_calls_scalar test_threads_scalar test_ranges_scalar"
cmake --build "$build" --target $tests >/dev/null
status=0
for t in $tests; do
    valgrind --tool=memcheck --leak-check=full --show-leak-kinds=definite,indirect,possible --errors-for-leak-kinds=definite,indirect,possible \
        --error-exitcode=99 --quiet "$build/$t" || status=1
done
[ $status -eq 0 ] && echo "valgrind: 0 errors, 0 bytes lost" || echo "valgrind: FAILED"
exit $status
