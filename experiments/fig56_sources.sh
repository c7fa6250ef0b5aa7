#!/usr/bin/env bash
# Train the six Fig. 5.6 sources (docs/results.md): 200,000 SAC steps each, seed 1000 + i,
# one at a time, into runs/fig56/src-<label>. Then `python experiments/fig56.py` consolidates them.
# LABELS="idp hopper" trains only those (two processes can split the six).
set -euo pipefail
runs=${1:-runs/fig56}
steps=${STEPS:-200000}
labels=${LABELS:-ip-dense idp hopper walker2d halfcheetah swimmer}
mkdir -p "$runs"
i=0
for spec in "ip-dense InvertedPendulum-v5 dense" "idp InvertedDoublePendulum-v5 default" \
            "hopper Hopper-v5 default" "walker2d Walker2d-v5 default" \
            "halfcheetah HalfCheetah-v5 default" "swimmer Swimmer-v5 default"; do
  read -r label env reward <<<"$spec"
  seed=$((1000 + i)); i=$((i + 1))
  [[ " $labels " == *" $label "* ]] || continue
  [ -e "$runs/src-$label/summary.json" ] && continue
  rm -rf "$runs/src-$label"
  start=$(date +%s)
  simknot train --env "$env" --reward "$reward" --steps "$steps" --seeds "$seed" \
    --eval-every 20000 --eval-episodes 5 --out "$runs/src-$label" --no-progress \
    > "$runs/src-$label.log"
  echo "$label: $(( $(date +%s) - start )) s"
done
