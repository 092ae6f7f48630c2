#!/usr/bin/env bash
# The load benchmark of the classifier server (issue 16, acceptance 7; docs/performance.md,
# "Load generator"). Builds nothing: give it a build directory that has bin/cep-load and
# bin/cep-echo-server (and bin/cep-server for the server's part).
#
#   bench/load/run_load.sh BUILD_DIR [options]
#
#   --out DIR            where the JSONs, logs and table.md go (default: a new /tmp/cep-load-XXXX)
#   --seconds S          sending time of each run [s] (default 10)
#   --rate-hz R          frames per second per robot (default 1000)
#   --robots "K ..."     the robot counts (default "1 8 32")
#   --rounds N           repeat the interleaved runs N times (default 1)
#   --batch B            frames per message (default 1)
#   --registry DB        also start BUILD_DIR/bin/cep-server on this registry and measure it
#                        (without it only the echo anchor runs)
#   --server-args "..."  more arguments for cep-server (default "--http 127.0.0.1:0")
#   --load-args "..."    more arguments for cep-load (e.g. "--stream-rate-hz 500 --task T")
#   --server-cpu C       CPU of the servers (default 0)     --load-cpu C  CPU of cep-load (default 1)
#
# Both servers run at the same time, pinned to one CPU with taskset; cep-load is pinned to the
# other. For each K the echo server and cep-server are measured one after the other (echo
# first), so slow drifts of the shared machine hit both alike. table.md holds one row per run
# and, with --registry, the ratio of cep-server's p99 to the echo's per K.
set -euo pipefail

usage() { sed -n '2,24p' "$0" | sed 's/^# \{0,1\}//'; exit "${1:-2}"; }
[ $# -ge 1 ] || usage
case "$1" in -h|--help) usage 0 ;; esac
BUILD=$(cd "$1" && pwd); shift
OUT="" SECONDS_PER_RUN=10 RATE=1000 ROBOTS="1 8 32" ROUNDS=1 BATCH=1 REGISTRY=""
SERVER_ARGS="--http 127.0.0.1:0" LOAD_ARGS="" SERVER_CPU=0 LOAD_CPU=1
while [ $# -gt 0 ]; do
  case "$1" in
    --out) OUT=$2 ;;
    --seconds) SECONDS_PER_RUN=$2 ;;
    --rate-hz) RATE=$2 ;;
    --robots) ROBOTS=$2 ;;
    --rounds) ROUNDS=$2 ;;
    --batch) BATCH=$2 ;;
    --registry) REGISTRY=$2 ;;
    --server-args) SERVER_ARGS=$2 ;;
    --load-args) LOAD_ARGS=$2 ;;
    --server-cpu) SERVER_CPU=$2 ;;
    --load-cpu) LOAD_CPU=$2 ;;
    -h|--help) usage 0 ;;
    *) echo "run_load.sh: unknown option '$1'" >&2; usage ;;
  esac
  shift 2
done
for bin in cep-load cep-echo-server; do
  [ -x "$BUILD/bin/$bin" ] || { echo "run_load.sh: $BUILD/bin/$bin is missing (build it: ninja -C $BUILD $bin)" >&2; exit 2; }
done
if [ -n "$REGISTRY" ]; then
  [ -x "$BUILD/bin/cep-server" ] || { echo "run_load.sh: $BUILD/bin/cep-server is missing" >&2; exit 2; }
  [ -f "$REGISTRY" ] || { echo "run_load.sh: registry '$REGISTRY' does not exist" >&2; exit 2; }
fi
[ -n "$OUT" ] || OUT=$(mktemp -d /tmp/cep-load-XXXXXX)
mkdir -p "$OUT"

PIDS=()
cleanup() {
  for pid in "${PIDS[@]}"; do
    kill -TERM "$pid" 2>/dev/null || true
  done
  for pid in "${PIDS[@]}"; do
    wait "$pid" 2>/dev/null || true
  done
}
trap cleanup EXIT

# start NAME COMMAND...: starts a server on CPU $SERVER_CPU; sets ADDRESS and PID from its
# "listening on HOST:PORT" line (20 s at most).
start() {
  local name=$1; shift
  taskset -c "$SERVER_CPU" "$@" >"$OUT/$name.out" 2>"$OUT/$name.log" &
  PID=$!
  PIDS+=("$PID")
  ADDRESS=""
  for _ in $(seq 200); do
    ADDRESS=$(grep -oE 'listening on [^ ]+:[0-9]+' "$OUT/$name.out" "$OUT/$name.log" 2>/dev/null |
              head -n 1 | sed 's/.*listening on //') || true
    [ -n "$ADDRESS" ] && return 0
    kill -0 "$PID" 2>/dev/null || break
    sleep 0.1
  done
  echo "run_load.sh: $name did not report 'listening on HOST:PORT' within 20 s; its log:" >&2
  cat "$OUT/$name.out" "$OUT/$name.log" >&2
  exit 1
}

start echo "$BUILD/bin/cep-echo-server" --listen 127.0.0.1:0
ECHO_ADDRESS=$ADDRESS ECHO_PID=$PID
TARGETS="echo"
if [ -n "$REGISTRY" ]; then
  # shellcheck disable=SC2086  # SERVER_ARGS is a list of words
  start server "$BUILD/bin/cep-server" --registry "$REGISTRY" --listen 127.0.0.1:0 $SERVER_ARGS
  SERVER_ADDRESS=$ADDRESS SERVER_PID=$PID
  TARGETS="echo server"
fi

{
  echo "date: $(date -u '+%Y-%m-%d %H:%M UTC')"
  echo "machine: $(nproc) CPUs, $(grep -m1 'model name' /proc/cpuinfo | sed 's/.*: //')"
  echo "command: bench/load/run_load.sh $BUILD --seconds $SECONDS_PER_RUN --rate-hz $RATE --robots \"$ROBOTS\" --rounds $ROUNDS --batch $BATCH${REGISTRY:+ --registry $REGISTRY --server-args \"$SERVER_ARGS\"} ${LOAD_ARGS:+--load-args \"$LOAD_ARGS\"}"
  echo "pinning: servers on CPU $SERVER_CPU, cep-load on CPU $LOAD_CPU (taskset)"
} >"$OUT/run.txt"

FAILED=0
for round in $(seq "$ROUNDS"); do
  for k in $ROBOTS; do
    for target in $TARGETS; do
      if [ "$target" = echo ]; then address=$ECHO_ADDRESS pid=$ECHO_PID; else address=$SERVER_ADDRESS pid=$SERVER_PID; fi
      json="$OUT/${target}_k${k}_r${round}.json"
      echo "run_load.sh: round $round, K=$k, $target ($address)" >&2
      # shellcheck disable=SC2086  # LOAD_ARGS is a list of words
      if ! taskset -c "$LOAD_CPU" "$BUILD/bin/cep-load" --server "$address" --robots "$k" --rate-hz "$RATE" \
           --seconds "$SECONDS_PER_RUN" --batch "$BATCH" --server-pid "$pid" --cpus "$LOAD_CPU" \
           --json "$json" $LOAD_ARGS 2>"$OUT/${target}_k${k}_r${round}.log"; then
        echo "run_load.sh: cep-load failed; see $OUT/${target}_k${k}_r${round}.log" >&2
        tail -n 3 "$OUT/${target}_k${k}_r${round}.log" >&2
        FAILED=1
      fi
      sleep 1
    done
  done
done

python3 - "$OUT" <<'PY' >"$OUT/table.md"
import json, pathlib, re, sys
out = pathlib.Path(sys.argv[1])
print("\n".join(f"- {line}" for line in (out / "run.txt").read_text().splitlines()))
print()
print("| round | K | target | frames sent | verdicts | dropped | late | errors | p50 [µs] | p99 [µs] | p99.9 [µs] | max [µs] | server CPU [µs/frame] | client CPU [µs/frame] |")
print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
runs = {}
for path in sorted(out.glob("*_k*_r*.json"), key=lambda p: (int(re.search(r"_r(\d+)", p.name)[1]), int(re.search(r"_k(\d+)", p.name)[1]), p.name)):
    target, k, rnd = re.match(r"(\w+?)_k(\d+)_r(\d+)\.json", path.name).groups()
    j = json.loads(path.read_text())
    runs[(rnd, int(k), target)] = j
    f = lambda v, d=1: "–" if v is None else f"{v:.{d}f}"
    print(f"| {rnd} | {k} | {target} | {j['frames_sent']} | {j['verdicts']} | {j['dropped']} | {j['late_frames']} | {j['errors']} | "
          f"{f(j['p50_us'])} | {f(j['p99_us'])} | {f(j['p999_us'])} | {f(j['max_us'])} | {f(j['server_cpu_us_per_frame'])} | {f(j['client_cpu_us_per_frame'])} |")
ratios = [(rnd, k, runs[(rnd, k, "server")]["p99_us"] / runs[(rnd, k, "echo")]["p99_us"])
          for (rnd, k, target) in sorted(runs) if target == "server" and (rnd, k, "echo") in runs and runs[(rnd, k, "echo")]["p99_us"] > 0]
if ratios:
    print()
    print("| round | K | cep-server p99 / echo p99 |")
    print("|---|---|---|")
    for rnd, k, ratio in ratios:
        print(f"| {rnd} | {k} | {ratio:.2f} |")
PY
cat "$OUT/table.md"
echo "run_load.sh: results in $OUT" >&2
exit "$FAILED"
