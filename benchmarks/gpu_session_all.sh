#!/usr/bin/env bash
# One GPU call (<= 10 minutes) doing the highest-priority GPU work of issues 2 and 4:
# the Q(lambda) engine benchmark, the MJX benchmark, and CQ(lambda) vs Q(lambda) at 1000
# replicates on both backends. carry [".whl"]; run from the repository root with $OUT set.
set -u
source benchmarks/gpu_setup.sh
{
run 190 python3 -m hrljax.cli bench q_lambda_bag_shake --runs 1,1000,10000,100000,1000000 --numpy-runs 1 \
    --set env.reward_timing=per_reading --out "$OUT/bench_qlambda.jsonl"
run 170 python3 benchmarks/bench_mjx.py --runs 1,1000,32000 --repeats 1 --out "$OUT/bench_mjx.json"
run 60 python3 -m hrljax.cli run cq_lambda_vs_q_lambda --quiet --out gpu_results/cq_lambda_vs_q_lambda
run 130 python3 -m hrljax.cli run cq_lambda_vs_q_lambda --quiet --set env.backend=mjx --set env.reward_timing=episode_end \
    --out gpu_results/cq_lambda_vs_q_lambda_mjx
} > "$OUT/log.txt" 2>&1
tar czf "$OUT/gpu_results.tgz" --exclude='runs.parquet' --exclude='done.parquet' gpu_results
grep -E "^== |x NumPy|^ +[0-9]+ |bags|device" "$OUT/log.txt" | head -40
