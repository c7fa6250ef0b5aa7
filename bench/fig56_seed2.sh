#!/usr/bin/env bash
# After bench/fig56_sources.sh: the third target seed of Fig. 5.6, then a spot check that the
# retrained sources reproduce seed 0's cells (IP-dense target), then the 3-seed summary
# pooled with the committed 2-seed one.
set -euo pipefail
start=$(date +%s)
python bench/fig56.py --seeds 2 > runs/fig56/seed2.json
echo "seed 2: $(( $(date +%s) - start )) s"
python bench/fig56.py --seeds 0 --targets ip-dense > runs/fig56/seed0-ip.json
echo "seed 0 spot check: $(( $(date +%s) - start )) s"
python bench/fig56.py --summary-only --seeds 2 --prior bench/results/fig56_cpu.json --markdown \
  > runs/fig56/pooled.json 2> runs/fig56/pooled.md
echo "done: $(( $(date +%s) - start )) s"
