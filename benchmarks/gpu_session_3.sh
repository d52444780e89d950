#!/usr/bin/env bash
# One GPU call (<= 10 minutes) per phase. carry [".whl"]; run from the repository root with $OUT set.
#   phase 1: the MJX benchmark and CQ(lambda) vs Q(lambda) at 1000 replicates on MJX (issue 4)
#   phase 2: q_lambda_bag_shake_mjx at SEEDS (default 256) replicates per cell (issue 4)
#   phase 3: the Q(lambda) engine benchmark and CQ(lambda) vs Q(lambda), kinematic (issue 2)
#   phase 4: the MJX benchmark, then the per-step latency at 2000 bags of variants that
#            change no result (mjx_unroll, XLA's command buffers; ls4, the line search
#            before 2026-12-16); the fastest is benchmarked again at 10^4 and 3.2x10^4 bags
#            beside CPU MuJoCo and written to /tmp/hrljax_best.sh, which phase 5 sources
#            on the same warm machine
#   phase 5: CQ(lambda) vs Q(lambda) on MJX, 1000 replicates, one program, fastest variant
#   phase 6: phases 4 and 5 cut to one call: the benchmark (with 2000 bags), command buffers
#            at 2000 bags, and CQ vs Q on MJX with them if they were 5 % faster, in the time left;
#            then, if time is left, the kernels of one physics step (benchmarks/mjx_kernels.py)
#   phase 7: IT_bf wall following at its GPU replicates (1000 robots), then the four kinds of
#            human (256 each) in the time left (REPRODUCE.md section 4)
#   phase 8: DQN table balancing, Table 2 at the paper's size (3 policies x 20 runs x 50 000
#            episodes, 128 x 170 RGB: one chunk of 60 runs, 150 000 sequential moves; about
#            11 min on an H200, so two calls: its runs are saved every 5 000 episodes, and
#            rerunning the phase on the same warm machine continues a cut-off call)
#            (REPRODUCE.md section 5)
#   phase 9: DQN Table 1 (six programs of 30 runs); a rerun continues what a cut-off call left
#   phase 10: MuJoCo Warp (env.mjx_impl = warp): the benchmark beside CPU MuJoCo, then CQ vs Q on
#            MJX at 1000 replicates, one program (issue 4's two targets on the other implementation).
#            warp-lang is over the 64 MiB a call carries: benchmarks/warp_pieces.sh cuts it into
#            .warp1/, .warp2/, ..., carried one per call on the same warm machine (they stay there),
#            the last with this phase
#   phase 11: phase 4's owed half in one call: the substep loop unrolled (mjx_unroll = 2, 4, 8; the
#            same arithmetic, fewer loop iterations) against the default at 2000 bags, then CQ vs Q
#            on MJX at 1000 replicates with the fastest if it beats the default by 5 %; then, in the
#            time left, the kernels of one physics step by MJX function (benchmarks/mjx_kernels.py)
#   phase 13: DQN Table 1's four smaller cells (84 x 112 and 84 x 84, RGB and grey; phase 9's last four
#            programs, about 3 min each on an H100, so two calls on one warm machine, the second
#            continuing the first's saves); its 128 x 170 cells are docs/records/dqn_table_images_128_30seeds_50k_h100/
#   phase 14: a gamma slice of dqn_table_grid at the paper's 50 000 episodes (alpha 0.005, gamma 0.1 and 0.9,
#            greedy and 10-greedy, 84 x 84 RGB, 20 runs a cell: one program of 80 runs; Fig. 10a's
#            "higher OPCR at lower gamma"); saved every 5 000 episodes, a rerun continues a cut-off call
#   phase 15: IT_bf's four kinds of human alone (itbf_human_kinds, 256 robots each; about 5 min on an
#            H200, 9 on an H100), remade for the fair observer's errors of 2026-12-24 (README, IT_bf)
#   phase 16: phase 12's first half alone, the CQ(lambda) advisor sweep at 200 a cell (25 s on an H100)
#   phase 17: where a physics step's time goes on the device (benchmarks/mjx_profile.py): a Perfetto
#            trace at 1 and 2000 bags, kernels' busy time against the gaps between them, with XLA's
#            default command buffers and with none; then the step's latency at 2000 bags with none,
#            the default and the loops' (WHILE, CONDITIONAL) command buffers, untraced
#   phase 12: the CQ(lambda) advisor sweep at its GPU replicates (576 cells x 200 runs, kinematic; README,
#            CQ(lambda)), then IT_bf wall following at 1000 robots in the time left (phase 7's first half)
# 2026-12-14 on one H100, with the MJX numerics of that morning (two Newton iterations,
# table friction): the benchmark 74 s, CQ vs Q on MJX as two programs
# (cq_lambda_vs_q_lambda --set env.backend=mjx) 383 s, phase 2 190 s, phase 3 85 s.
# 2026-12-19 on one H200, current defaults: phase 6 227 s, phase 10 464 s (.warp1 carried with phase 6,
# .warp2 with a short call, .warp3 with phase 10, on one warm machine; benchmarks/records/2026-12-19-h200/).
# 2026-12-23 on one H100: phase 6 279 s; phase 9's 128 x 170 programs about 6.5 min each, its 84 x 112 RGB
# one about 3 min (benchmarks/records/2026-12-23-h100/).
# 2026-12-20 on one H200: phase 11 194 s, phase 12 392 s, phase 7's second half alone 304 s, phase 8
# 566 s (cut after the save at 40 000 episodes) + 147 s continuing (benchmarks/records/2026-12-20-h200/).
set -u
phase=${1:-1}; seeds=${2:-256}  # BUDGET_S: phase 13's seconds (less where another phase ran first in the call)
source benchmarks/gpu_setup.sh
log="$OUT/log$phase.txt"
cmdbuf=--xla_gpu_enable_command_buffer=FUSION,CUBLAS,CUBLASLT,CUSTOM_CALL,CUDNN,WHILE,CONDITIONAL
mkdir -p /tmp/var
variant() {  # NAME XLA_FLAGS [bench_mjx options: --set SETTING=VALUE ...]: one result-preserving variant at 2000 bags
  XLA_FLAGS="$2" run 55 python3 benchmarks/bench_mjx.py --runs 2000 --actions 10 --repeats 2 \
    --no-cpu --out "/tmp/var/$1.json" "${@:3}"
}
pick_fastest() {  # writes and sources /tmp/hrljax_best.sh (XLA_FLAGS, HRLJAX_SETS), which phase 5 reads
  python3 benchmarks/fastest_variant.py /tmp/var --bags 2000 > /tmp/hrljax_best.sh
  cat /tmp/hrljax_best.sh; source /tmp/hrljax_best.sh
}
cq_vs_q() {  # LIMIT: CQ(lambda) vs Q(lambda) on MJX, 1000 replicates, one program, with the chosen variant
  echo "XLA_FLAGS='${XLA_FLAGS:-}' env settings: '${HRLJAX_SETS:-}'"
  run "$1" python3 -m hrljax.cli run cq_lambda_vs_q_lambda_mjx --quiet \
    $(for s in ${HRLJAX_SETS:-}; do echo --set "env.$s"; done) --out gpu_results/cq_lambda_vs_q_lambda_mjx
}
kernels_in_time_left() {  # the kernels of one physics step as this GPU's compiler emits them (default flags)
  local left=$((590 - SECONDS)); [ "$left" -gt 20 ] && XLA_FLAGS= run "$left" python3 benchmarks/mjx_kernels.py \
    --bags 2000 --out "$OUT/mjx_kernels.json"
}
{
case "$phase" in
1) run 170 python3 benchmarks/bench_mjx.py --runs 1,1000,10000,32000 --repeats 1 --out "$OUT/bench_mjx.json"
   run 400 python3 -m hrljax.cli run cq_lambda_vs_q_lambda_mjx --quiet --out gpu_results/cq_lambda_vs_q_lambda_mjx ;;
2) run 570 python3 -m hrljax.cli run q_lambda_bag_shake_mjx --seeds "$seeds" --out gpu_results/q_lambda_bag_shake_mjx ;;
3) run 150 python3 -m hrljax.cli bench q_lambda_bag_shake --runs 1,1000,10000,100000,1000000 --numpy-runs 1 \
       --set env.reward_timing=per_reading --out "$OUT/bench_qlambda.jsonl"
   run 60 python3 -m hrljax.cli run cq_lambda_vs_q_lambda --quiet --out gpu_results/cq_lambda_vs_q_lambda ;;
4) run 140 python3 benchmarks/bench_mjx.py --runs 1,1000,10000,32000 --repeats 1 --out "$OUT/bench_mjx.json"
   variant default ""
   variant ls4 "" --set mjx_ls_iterations=4
   variant unroll4 "" --set mjx_unroll=4
   variant cmdbuf "$cmdbuf"
   variant cmdbuf_unroll4 "$cmdbuf" --set mjx_unroll=4
   pick_fastest
   # the fastest variant where throughput counts, against CPU MuJoCo again in the same process
   [ -n "$HRLJAX_SETS$XLA_FLAGS" ] && run 100 python3 benchmarks/bench_mjx.py --runs 10000,32000 --repeats 1 \
     $(for s in $HRLJAX_SETS; do echo --set "$s"; done) --out /tmp/var/best_with_cpu.json
   tar czf "$OUT/variants.tgz" -C /tmp var ;;
5) source /tmp/hrljax_best.sh; cq_vs_q 560 ;;
7) run 300 python3 -m hrljax.cli run itbf_wall_following --quiet --out gpu_results/itbf_wall_following
   run $((585 - SECONDS)) python3 -m hrljax.cli run itbf_human_kinds --quiet --out gpu_results/itbf_human_kinds ;;
8) run 585 python3 -m hrljax.cli run dqn_table_exploration --checkpoint-every 5000 --out gpu_results/dqn_table_exploration ;;
9) run 585 python3 -m hrljax.cli run dqn_table_images --checkpoint-every 5000 --out gpu_results/dqn_table_images ;;
13) run $((${BUDGET_S:-560} - SECONDS)) python3 -m hrljax.cli run dqn_table_images --checkpoint-every 5000 \
      --set 'env.image_size=["84x112","84x84"]' --out gpu_results/dqn_table_images_84 ;;
14) run $((${BUDGET_S:-585} - SECONDS)) python3 -m hrljax.cli run dqn_table_grid --checkpoint-every 5000 \
      --set learner.alpha=0.005 --set 'learner.gamma=[0.1,0.9]' --set 'learner.epsilon=[0.0,0.1]' \
      --set env.image_size=84x84 --out gpu_results/dqn_table_grid_gamma_slice ;;
15) run 585 python3 -m hrljax.cli run itbf_human_kinds --quiet --out gpu_results/itbf_human_kinds ;;
16) run 300 python3 -m hrljax.cli run cq_lambda_advisor_sweep --quiet --out gpu_results/cq_lambda_advisor_sweep ;;  # 12 without IT_bf
6) run 130 python3 benchmarks/bench_mjx.py --runs 1,1000,2000,10000,32000 --repeats 1 --out "$OUT/bench_mjx.json"
   cp "$OUT/bench_mjx.json" /tmp/var/default.json
   variant cmdbuf "$cmdbuf" --actions 20 --repeats 1  # as the benchmark measured the default
   pick_fastest
   cq_vs_q $((585 - SECONDS))
   kernels_in_time_left ;;
11) variant default ""
    for u in 2 4 8; do variant "unroll$u" "" --set mjx_unroll=$u; done
    pick_fastest
    tar czf "$OUT/variants.tgz" -C /tmp var  # before CQ vs Q, which a short call may cut
    [ -n "$HRLJAX_SETS" ] && cq_vs_q $((500 - SECONDS))
    kernels_in_time_left ;;
17) run 200 python3 benchmarks/mjx_profile.py --bags 1,2000 --out "$OUT/mjx_profile.json"
    XLA_FLAGS=--xla_gpu_enable_command_buffer= run 120 python3 benchmarks/mjx_profile.py --bags 2000 \
      --trace-dir /tmp/mjx_profile_nocmdbuf --out "$OUT/mjx_profile_nocmdbuf.json"
    cp "$(ls -t /tmp/mjx_profile/bags2000/plugins/profile/*/perfetto_trace.json.gz | head -1)" "$OUT/trace_2000.json.gz"
    variant default ""
    variant nocmdbuf --xla_gpu_enable_command_buffer=
    variant cmdbuf "$cmdbuf"
    tar czf "$OUT/variants.tgz" -C /tmp var ;;
12) run 300 python3 -m hrljax.cli run cq_lambda_advisor_sweep --quiet --out gpu_results/cq_lambda_advisor_sweep
    run $((585 - SECONDS)) python3 -m hrljax.cli run itbf_wall_following --quiet --out gpu_results/itbf_wall_following ;;
10) python3 -c "import lzma, sys, tarfile; tarfile.open(fileobj=lzma.open(sys.stdin.buffer), mode='r|').extractall('/tmp/site')" \
     < <(cat .warp[0-9]/part-*) || { echo "warp-lang pieces missing or cut: $(ls -d .warp* 2>&1)"; exit 1; }
   python3 -c "import warp; print('warp-lang', warp.__version__)" >> "$OUT/device.txt" 2>&1
   run 240 python3 benchmarks/bench_mjx.py --runs 1,1000,2000,10000,32000 --repeats 1 --set mjx_impl=warp \
     --out "$OUT/bench_mjx_warp.json"
   run $((585 - SECONDS)) python3 -m hrljax.cli run cq_lambda_vs_q_lambda_mjx --quiet --set env.mjx_impl=warp \
     --out gpu_results/cq_lambda_vs_q_lambda_mjx_warp ;;
esac
} > "$log" 2>&1
# runs.parquet comes back where it is small (DQN: a few MB, for `hrljax table --last 50`); the runs'
# saved networks (partial/, about 1 GB for DQN Table 2) never fit what a call brings back
for d in $(find gpu_results -name runs.parquet); do  # a folder of parts
  [ "$(du -sm "$d" | cut -f1)" -gt 20 ] && echo "$d"; done > /tmp/big_parquets.txt
tar czf "$OUT/gpu_results_$phase.tgz" --exclude-from=/tmp/big_parquets.txt --exclude='done.parquet' \
  --exclude='partial' gpu_results
grep -E "^== |^N=|x NumPy|results in|kernels and" "$log" | head -40
