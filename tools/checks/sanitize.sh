#!/usr/bin/env bash
# Builds the classifier server's tests and the service edge's tests with ThreadSanitizer and
# with AddressSanitizer + UndefinedBehaviorSanitizer, runs them, and fails on any report.
# Not part of .ci/run (each sanitizer build takes about 15 min on 2 cores); docs/server.md
# ("How it is checked") says when to run it.
#
# Usage: tools/checks/sanitize.sh [thread|address|all] [--jobs N]
#   thread   build-tsan/ with -DCEP_SANITIZE=thread (suppressions: tools/tsan.supp)
#   address  build-asan/ with -DCEP_SANITIZE=address (ASan + UBSan, UB aborts)
#   all      both, one after the other (the default)
#
# What runs, in each build: every test of cep_server_tests (streams, Watch, ListSessions,
# health, reflection, metrics, bad input, slow and stalled readers, hot swap with cep-trainer
# activate in another process, tokens, TLS, the binary's SIGTERM drain), cep_rpc_tests (status
# mapping, tokens, TLS), cep_trainer_service_tests (the Trainer and Registry services the
# server hosts, their error paths and token checks) and cep_robotd_tests (the robot daemon:
# watchdog, lock-step and paced runs, a server that goes away, reconnect, resume). The cep-server and cep-trainer processes
# the tests start are built with the same sanitizer; every process writes its reports to
# <build>/sanitizer-logs/, and the script fails when a test fails or a report is written there.
# Exit status: 0 clean, 1 a test failed or a sanitizer reported, 2 misuse.
set -euo pipefail

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
which="all"
jobs="${CEP_JOBS:-$(nproc)}"
while [[ $# -gt 0 ]]; do
  case "$1" in
    thread|address|all) which="$1" ;;
    --jobs) jobs="${2:?--jobs needs a number}"; shift ;;
    -h|--help) sed -n '2,18p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) echo "sanitize.sh: unknown argument '$1' (thread, address, all, --jobs N)" >&2; exit 2 ;;
  esac
  shift
done

launcher=()
if command -v ccache > /dev/null; then
  launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache -DCMAKE_C_COMPILER_LAUNCHER=ccache)
fi

run_one() {
  local sanitizer="$1" dir="$2"
  local build="$root/$dir" logs="$root/$dir/sanitizer-logs" status=0
  echo "== $sanitizer: building $dir"
  mkdir -p "$build"
  cmake -S "$root" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCEP_SANITIZE="$sanitizer" \
    -DCEP_BUILD_BENCH=OFF "${launcher[@]}" > "$build/configure.log" 2>&1 ||
    { cat "$build/configure.log"; return 1; }
  cmake --build "$build" -j "$jobs" --target cep_server_tests cep_rpc_tests cep_trainer_service_tests cep_robotd_tests cep-server cep-trainer cep-robotd
  rm -rf "$logs" && mkdir -p "$logs"
  export TSAN_OPTIONS="suppressions=$root/tools/tsan.supp log_path=$logs/tsan second_deadlock_stack=1 history_size=7"
  export ASAN_OPTIONS="log_path=$logs/asan detect_leaks=1 strict_string_checks=1"
  export UBSAN_OPTIONS="log_path=$logs/ubsan print_stacktrace=1 halt_on_error=1"
  local tmp
  tmp="$(mktemp -d "${TMPDIR:-/tmp}/cep-sanitize.XXXXXX")"
  for test in cep_server_tests cep_rpc_tests cep_trainer_service_tests cep_robotd_tests; do
    echo "== $sanitizer: $test"
    if ! (cd "$tmp" && TMPDIR="$tmp" "$build/bin/$test" > "$logs/$test.out" 2>&1); then
      echo "FAILED: $test (output: $logs/$test.out)"
      tail -n 30 "$logs/$test.out"
      status=1
    else
      grep -E '^\[  PASSED  \]' "$logs/$test.out" || true
    fi
  done
  rm -rf "$tmp"
  local reports
  reports="$(find "$logs" -name 'tsan.*' -o -name 'asan.*' -o -name 'ubsan.*' | sort)"
  if [[ -n "$reports" ]]; then
    echo "== $sanitizer: reports written:"
    for r in $reports; do
      echo "--- $r"
      head -n 60 "$r"
    done
    status=1
  else
    echo "== $sanitizer: no reports"
  fi
  return "$status"
}

result=0
if [[ "$which" == thread || "$which" == all ]]; then run_one thread build-tsan || result=1; fi
if [[ "$which" == address || "$which" == all ]]; then run_one address build-asan || result=1; fi
exit "$result"
