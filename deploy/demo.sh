#!/usr/bin/env bash
# The main job, on embedded defaults (README command 1):
#   1. build CEP (installs the Debian packages first);
#   2. `cep demo`: the core pipeline end to end on the bundled sample recordings (seconds);
#   3. the MuJoCo twin records the thesis' paper dataset (out/paper/);
#   4. `cep-trainer train`: TBM labelling, 10-fold CV over a 6 x 6 (log2 C, log2 gamma) grid
#      grouped by recording and thesis-style, final fit, published into the SQLite registry
#      var/cep.db and activated (a few minutes on 2 cores; progress is shown);
#   5. `cep-trainer evaluate`: the held-out half replayed frame by frame through the model.
# Re-running adds a new model version; recordings already in the registry are recognised.
# Set CEP_DEMO_QUICK=1 to stop after step 2.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bin="$root/build/bin"
"$root/deploy/build.sh"

echo "== 1/4 core demo on data/samples"
"$bin/cep" demo --samples "$root/data/samples" --out "$root/out/demo"
if [ "${CEP_DEMO_QUICK:-0}" = "1" ]; then exit 0; fi

echo "== 2/4 the twin records the paper dataset into out/paper"
"$bin/cep-sim" dataset paper --out "$root/out/paper" | tail -n 1

echo "== 3/4 training a TBM model into var/cep.db"
mkdir -p "$root/var"
"$bin/cep-trainer" --registry "$root/var/cep.db" train --recordings "$root/out/paper" --method tbm --activate

echo "== 4/4 held-out evaluation of the active model"
"$bin/cep-trainer" --registry "$root/var/cep.db" evaluate
"$bin/cep-trainer" --registry "$root/var/cep.db" export 0 --out "$root/out/model.cepmodel" --report "$root/out/model_report.html"
echo "Registry: var/cep.db (build/bin/cep-trainer --registry var/cep.db models); the active model and its report: out/model.cepmodel, out/model_report.html"
