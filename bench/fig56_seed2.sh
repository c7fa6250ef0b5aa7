#!/usr/bin/env bash
# After bench/fig56_sources.sh: the third target seed of Fig. 5.6 (two processes, three
# targets each, after the six sources are consolidated once), then a spot check that the
# retrained sources reproduce seed 0's cells (IP-dense target), then the 3-seed summary
# pooled with the committed 2-seed one.
set -euo pipefail
out=runs/fig56
start=$(date +%s)
python bench/fig56.py --seeds 2 --targets none > /dev/null  # consolidate the sources once
echo "sources consolidated: $(( $(date +%s) - start )) s"
python bench/fig56.py --seeds 2 --targets hopper,walker2d,ip-dense > "$out/seed2-a.json" 2> "$out/seed2-a.log" &
python bench/fig56.py --seeds 2 --targets halfcheetah,swimmer,idp > "$out/seed2-b.json" 2> "$out/seed2-b.log" &
wait
echo "seed 2: $(( $(date +%s) - start )) s"
python bench/fig56.py --seeds 0 --targets ip-dense > "$out/seed0-ip.json" 2> "$out/seed0-ip.log"
echo "seed 0 spot check: $(( $(date +%s) - start )) s"
python bench/fig56.py --summary-only --seeds 2 --prior bench/results/fig56_cpu.json --markdown \
  > "$out/pooled.json" 2> "$out/pooled.md"
echo "done: $(( $(date +%s) - start )) s"
