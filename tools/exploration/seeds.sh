#!/usr/bin/env bash
# Issue #3 acceptance 3 over several dataset seeds, with the product's own commands: for each
# seed, record the paper set, find the best single-threshold rules (task vs control, in-sample and
# from the train split scored on the test split; control vs collision in-sample, on the window
# features and with the planned-motion features too), train a model
# with the given trainer options and replay the test split through the pipeline. One line per
# seed, then the means.
#
#   tools/exploration/seeds.sh [--seeds "2026 7 11 13"] [--eval "--filter 1"] -- TRAIN OPTIONS...
#   e.g. tools/exploration/seeds.sh --eval "--filter 1" -- --method hybrid --tbm-k 5 \
#          --dbm-threshold-factor 0.5 --dbm-none-factor 1 --log2-c 1,3,5,7 \
#          --log2-gamma -9,-7,-5,-3 --classifier-input deviation
#
# Needs python3 (standard library only). Work files go to ${WORK:-/tmp/cep-seeds}; a seed's
# dataset is recorded once and reused. About 40 s per seed for HYBRID on 2 cores.
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/../.." && pwd)"
BIN="${BIN:-$ROOT/build/bin}"
WORK="${WORK:-/tmp/cep-seeds}"
SEEDS="2026 7 11 13 3 5 17 19"
EVAL=""
while [[ $# -gt 0 ]]; do
  case "$1" in
    --seeds) SEEDS="$2"; shift 2 ;;
    --eval) EVAL="$2"; shift 2 ;;
    --) shift; break ;;
    *) echo "seeds.sh: unknown option $1 (train options go after --)" >&2; exit 2 ;;
  esac
done
mkdir -p "$WORK"
rows="$WORK/rows.txt"
: > "$rows"
printf '| seed | rule in-sample | rule train -> test | pipeline four-class | task vs human | false stops | missed collisions | control vs collision: rule in-sample, with planned motion, pipeline |\n|---|---|---|---|---|---|---|---|\n'
for s in $SEEDS; do
  data="$WORK/paper_$s"
  [[ -f "$data/manifest.json" ]] || "$BIN/cep-sim" dataset paper --out "$data" --seed "$s" > /dev/null
  sep="$("$BIN/cep" separability --recordings "$data" 2> /dev/null)"
  insample="$(awk -F'|' '/best rule, in-sample/ {gsub(/[ %]/, "", $4); print $4; exit}' <<< "$sep")"
  heldout="$(awk -F'|' '/split train, scored on split test/ {split($4, a, "%"); gsub(/ /, "", a[1]); print a[1]; exit}' <<< "$sep")"
  # Control vs collision: the best rule on window features only (the event-wide descriptors are
  # not known at decision time).
  sep_cc="$("$BIN/cep" separability --recordings "$data" --classes control_contact,collision 2> /dev/null)"
  cc_rule="$(awk -F'|' '/best rule, in-sample/ {gsub(/[ %]/, "", $4); print $4; exit}' <<< "$sep_cc")"
  # The same with the planned-motion features against each recording's reference run.
  sep_ccm="$("$BIN/cep" separability --recordings "$data" --classes control_contact,collision --motion-features 2> /dev/null)"
  cc_rule_m="$(awk -F'|' '/best rule, in-sample/ {gsub(/[ %]/, "", $4); print $4; exit}' <<< "$sep_ccm")"
  db="$WORK/model_$s.db"
  rm -f "$db" "$db"-*
  "$BIN/cep-trainer" --registry "$db" train --recordings "$data" --quiet "$@" > "$WORK/train_$s.log"
  # shellcheck disable=SC2086
  "$BIN/cep-trainer" --registry "$db" evaluate 1 --json "$WORK/eval_$s.json" $EVAL > "$WORK/eval_$s.txt"
  python3 - "$WORK/eval_$s.json" "$s" "$insample" "$heldout" "$rows" "$cc_rule" "$cc_rule_m" <<'PY'
import json, sys
j = json.load(open(sys.argv[1]))
four = 100 * j["decision_verdict_correct_task_control_balanced"]
tvh = 100 * j["decision_task_vs_human_balanced"]
cvc = 100 * j["decision_control_vs_collision_balanced"]
row = (sys.argv[2], float(sys.argv[3]), float(sys.argv[4]), four, tvh, j["false_stops"], j["missed_collisions"],
       float(sys.argv[6]), float(sys.argv[7]), cvc)
print("| %s | %.1f %% | %.1f %% | %.1f %% | %.1f %% | %d | %d | %.1f %%, %.1f %%, %.1f %% |" % row)
with open(sys.argv[5], "a") as f:
    f.write(" ".join(str(x) for x in row) + "\n")
PY
done
python3 - "$rows" <<'PY'
import sys
rows = [l.split() for l in open(sys.argv[1]) if l.strip()]
n = len(rows)
mean = lambda i: sum(float(r[i]) for r in rows) / n
print("| mean of %d | %.1f %% | %.1f %% | %.1f %% | %.1f %% | %.1f | %d in all | %.1f %%, %.1f %%, %.1f %% |" % (
    n, mean(1), mean(2), mean(3), mean(4), mean(5), sum(int(r[6]) for r in rows), mean(7), mean(8), mean(9)))
PY
