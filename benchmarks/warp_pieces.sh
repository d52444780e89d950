#!/usr/bin/env bash
# Cuts the installed warp-lang (NVIDIA Warp, for env.mjx_impl = warp) into pieces that the
# device tool can carry: .warp1/, .warp2/, ... (git-ignored), each at most PIECE_MB (default
# 54; the first call also carries .whl/, so give it FIRST_MB, default 22: a call carries at most 64 MiB,
# the working tree (~8 MB) included). Phase 10 of
# benchmarks/gpu_session_3.sh puts them together again (xz, read by Python's lzma: the GPU
# machine has Python, not necessarily xz or zstd). Run from the repository root:
#   bash benchmarks/warp_pieces.sh .venv/lib/python3.11/site-packages
# then, on one warm machine: run(carry [".whl", ".warp1"]) for any phase, run(carry [".warp2"])
# with a short command, ..., and the last piece with `bash benchmarks/gpu_session_3.sh 10`.
set -eu
site=${1:?site-packages folder holding warp/}
first_mb=${FIRST_MB:-22}; piece_mb=${PIECE_MB:-54}
version=$(ls -d "$site"/warp_lang-*.dist-info | sed 's/.*warp_lang-\(.*\)\.dist-info/\1/')
rm -rf .warp[0-9] /tmp/warp_pieces && mkdir -p /tmp/warp_pieces
# the tests, examples and caches are not needed to run kernels
tar -C "$site" --exclude='warp/tests' --exclude='warp/examples' --exclude='__pycache__' \
  -cf - warp "warp_lang-$version.dist-info" | xz -7 -T0 > /tmp/warp_pieces/warp.tar.xz
head -c $((first_mb << 20)) /tmp/warp_pieces/warp.tar.xz > /tmp/warp_pieces/first
tail -c +$(((first_mb << 20) + 1)) /tmp/warp_pieces/warp.tar.xz | split -b $((piece_mb << 20)) -d -a 2 - /tmp/warp_pieces/rest-
i=1; mkdir .warp1; mv /tmp/warp_pieces/first .warp1/part-00
for f in /tmp/warp_pieces/rest-*; do
  i=$((i + 1)); mkdir ".warp$i"; mv "$f" ".warp$i/part-$(printf %02d $((i - 1)))"
done
du -sh .warp[0-9] | sed "s/^/warp-lang $version: /"
