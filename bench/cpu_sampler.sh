#!/bin/bash
# The CPU use of the whole machine while a run runs, for bench/sequence_throughput.py --cpu:
# every 2 s, the time (epoch seconds) and the cumulative busy (user + nice + system) and idle
# (idle + iowait) jiffies of all CPUs. `bench/cpu_sampler.sh > cpu.log &`, killed after the run.
while true; do
  read -r _ u n s i w rest < /proc/stat
  echo "$(date +%s.%N) $((u+n+s)) $((i+w))"
  sleep 2
done
