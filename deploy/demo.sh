#!/usr/bin/env bash
# The main job, on embedded defaults: build CEP, then run the end-to-end demonstration
# of the core on the bundled sample recordings (data/samples/): fit the threshold
# detector on free air, label and train a contact type classifier, write the model
# artifact, and replay a held-out recording frame by frame through the per-frame
# pipeline (features, detector, fast SVM, reaction policy). Output goes to out/demo/.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$root/deploy/build.sh"
exec "$root/build/bin/cep" demo --samples "$root/data/samples" --out "$root/out/demo"
