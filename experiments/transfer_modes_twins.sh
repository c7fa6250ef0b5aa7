#!/usr/bin/env bash
# Issue #39's twin measurement: every Fig. 5.6 target against a knowledge base of the six
# 200,000-step sources (experiments/fig56_sources.sh, then `simknot kb add --model-epochs 50` each),
# scratch and SimKnoT in the given modes, 5 stacked seeds, one target after the other
# (python -m bench.transfer_modes; a finished run is not run again, so it resumes).
#   nice experiments/transfer_modes_twins.sh runs/fig56/kb runs/modes-twins
# TARGETS="Hopper-v5 Walker2d-v5" and MODES="warm-start,seed" narrow it; SEEDS overrides.
set -euo pipefail
kb=${1:?a knowledge base folder}
out=${2:-runs/modes-twins}
seeds=${SEEDS:-0,1,2,3,4}
modes=${MODES:-warm-start,seed}
targets=${TARGETS:-"InvertedPendulum-v5:dense InvertedDoublePendulum-v5:default Hopper-v5:default Walker2d-v5:default HalfCheetah-v5:default Swimmer-v5:default"}
mkdir -p "$out"
for target in $targets; do
  env=${target%%:*}
  reward=${target##*:}
  start=$(date +%s)
  python -m bench.transfer_modes --kb "$kb" --target "$env" --reward "$reward" \
    --modes "$modes" --seeds "$seeds" --out "$out/$env" > "$out-$env.json"
  echo "$env: $(( $(date +%s) - start )) s"
done
