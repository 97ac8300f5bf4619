#!/usr/bin/env bash
# \brief Install what is missing, build, and run every test (the README's test command).
# Usage: tools/test.sh [extra ctest args]    Long evaluations are not here: see bench/ and docs/.
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
"$here/tools/setup.sh" --no-build
cmake -S "$here" -B "$here/build" -DCMAKE_BUILD_TYPE=Release
cmake --build "$here/build" -j"$(nproc)"
cd "$here/build"
ctest --output-on-failure -j"$(nproc)" --timeout 600 "$@"
