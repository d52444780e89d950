#!/usr/bin/env bash
# One GPU call (<= 10 minutes) per phase. carry [".whl"]; run from the repository root with $OUT set.
#   phase 1: the MJX benchmark and CQ(lambda) vs Q(lambda) at 1000 replicates on MJX (issue 4)
#   phase 2: q_lambda_bag_shake_mjx at SEEDS (default 256) replicates per cell (issue 4)
#   phase 3: the Q(lambda) engine benchmark and CQ(lambda) vs Q(lambda), kinematic (issue 2)
# 2026-12-14 on one H100, with the MJX numerics of that morning (two Newton iterations,
# table friction): the benchmark 74 s, CQ vs Q on MJX as two programs
# (cq_lambda_vs_q_lambda --set env.backend=mjx) 383 s, phase 2 190 s, phase 3 85 s.
set -u
phase=${1:-1}; seeds=${2:-256}
source benchmarks/gpu_setup.sh
log="$OUT/log$phase.txt"
{
case "$phase" in
1) run 170 python3 benchmarks/bench_mjx.py --runs 1,1000,10000,32000 --repeats 1 --out "$OUT/bench_mjx.json"
   run 400 python3 -m hrljax.cli run cq_lambda_vs_q_lambda_mjx --quiet --out gpu_results/cq_lambda_vs_q_lambda_mjx ;;
2) run 570 python3 -m hrljax.cli run q_lambda_bag_shake_mjx --seeds "$seeds" --out gpu_results/q_lambda_bag_shake_mjx ;;
3) run 150 python3 -m hrljax.cli bench q_lambda_bag_shake --runs 1,1000,10000,100000,1000000 --numpy-runs 1 \
       --set env.reward_timing=per_reading --out "$OUT/bench_qlambda.jsonl"
   run 60 python3 -m hrljax.cli run cq_lambda_vs_q_lambda --quiet --out gpu_results/cq_lambda_vs_q_lambda ;;
esac
} > "$log" 2>&1
tar czf "$OUT/gpu_results_$phase.tgz" --exclude='runs.parquet' --exclude='done.parquet' gpu_results
grep -E "^== |^N=|x NumPy|results in" "$log" | head -40
