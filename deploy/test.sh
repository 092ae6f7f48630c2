#!/usr/bin/env bash
# Installs dependencies, builds CEP with -Werror, and runs the whole test suite (ctest).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$root/deploy/build.sh" -DCEP_WERROR=ON
cd "$root/build"
ctest --output-on-failure -j "${CEP_JOBS:-$(nproc)}" --timeout 600
