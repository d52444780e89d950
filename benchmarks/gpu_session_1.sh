#!/usr/bin/env bash
# One lease on a GPU machine, part 1: the engine benchmark (issue 2) and the GPU columns of
# the tabular experiments. Run from the repository root with $OUT set; ~10 minutes.
set -u
export PYTHONPATH=$PWD PYTHONUNBUFFERED=1 TF_CPP_MIN_LOG_LEVEL=2
mkdir -p gpu_results
{ nvidia-smi -L; nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader
  python3 -c "import jax, jaxlib; print('jax', jax.__version__, 'jaxlib', jaxlib.__version__, jax.devices())"; } \
  > "$OUT/device.txt" 2>&1
run() { local limit=$1; shift; echo "== $* (limit ${limit}s)"; timeout "$limit" "$@"; echo "== exit $? after ${SECONDS}s"; }
{
run 330 python3 -m hrljax.cli bench q_lambda_bag_shake --runs 1,1000,10000,100000,1000000 --numpy-runs 1 \
    --set env.reward_timing=per_reading --out "$OUT/bench_qlambda.jsonl"
for e in cq_lambda_vs_q_lambda mint_kitchen_advice mint_kitchen_subgoals mint_kitchen_feedback mint_sorting_feedback \
         q_lambda_bag_shake cq_lambda_advisor_sweep; do
  run 100 python3 -m hrljax.cli run "$e" --quiet --out "gpu_results/$e"
done
} > "$OUT/log.txt" 2>&1
tar czf "$OUT/gpu_results.tgz" --exclude='runs.parquet' --exclude='done.parquet' gpu_results
tail -5 "$OUT/log.txt"; grep -E "^== |runs |x NumPy|^ +[0-9]+ " "$OUT/log.txt" | head -40
