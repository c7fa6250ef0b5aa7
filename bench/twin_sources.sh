#!/usr/bin/env bash
# The twins of `bench.twin_alignment` (docs/results.md): for each label, a 30,000-step SAC source
# run (seed 1000) consolidated into a knowledge base of its own, and a target run of the same
# task, 10,000 steps, seeds 0, 1, 2 stacked, into runs/twin/. Two processes can split the labels:
#   LABELS=halfcheetah nice bench/twin_sources.sh & LABELS=swimmer nice bench/twin_sources.sh
set -euo pipefail
out=${1:-runs/twin}
labels=${LABELS:-halfcheetah swimmer}
mkdir -p "$out"
for spec in "halfcheetah HalfCheetah-v5" "swimmer Swimmer-v5" "hopper Hopper-v5" \
            "walker2d Walker2d-v5"; do
  read -r label env <<<"$spec"
  [[ " $labels " == *" $label "* ]] || continue
  start=$(date +%s)
  [ -e "$out/src-$label/summary.json" ] || simknot train --env "$env" --steps 30000 \
    --seeds 1000 --eval-every 10000 --eval-episodes 5 --out "$out/src-$label" --no-progress \
    > "$out/src-$label.out"
  [ -e "$out/tgt-$label/summary.json" ] || simknot train --env "$env" --steps 10000 \
    --seeds 0,1,2 --eval-every 0 --out "$out/tgt-$label" --no-progress > "$out/tgt-$label.out"
  [ -d "$out/kb-$label" ] || simknot kb add --kb "$out/kb-$label" --run "$out/src-$label" \
    --model-epochs 50 > "$out/kb-$label.out"
  echo "$label: $(( $(date +%s) - start )) s"
done
