#!/usr/bin/env bash
# Checks that `cep-sim dataset paper` and `cep-sim dataset painting` write byte-identical files
# (every CSV and manifest.json) to a baseline made from earlier code with the same build flags.
#
# Usage: tools/checks/datasets_identical.sh BIN_DIR BASELINE_DIR
#   BIN_DIR       directory holding cep-sim (e.g. build/bin)
#   BASELINE_DIR  directory holding paper-nofma.sha and painting-nofma.sha: `sha256sum *` run
#                 inside each dataset directory
# Exits 0 when both datasets match, 1 on a difference (the diff is printed), 2 on misuse.
set -euo pipefail

if [[ $# -ne 2 ]]; then
  echo "usage: $0 BIN_DIR BASELINE_DIR" >&2
  exit 2
fi
bin="$1/cep-sim"
baseline="$2"
if [[ ! -x "$bin" ]]; then
  echo "$0: no executable cep-sim in $1" >&2
  exit 2
fi

work="$(mktemp -d "${TMPDIR:-/tmp}/cep-datasets.XXXXXX")"
trap 'rm -rf "$work"' EXIT

status=0
for kind in paper painting; do
  expected="$baseline/$kind-nofma.sha"
  if [[ ! -f "$expected" ]]; then
    echo "$0: missing $expected" >&2
    exit 2
  fi
  "$bin" dataset "$kind" --out "$work/$kind" > "$work/$kind.log"
  if (cd "$work/$kind" && sha256sum -- *) | diff - "$expected" > "$work/$kind.diff"; then
    echo "$kind: identical ($(wc -l < "$expected") files)"
  else
    echo "$kind: DIFFERS from $expected:"
    cat "$work/$kind.diff"
    status=1
  fi
done
exit "$status"
