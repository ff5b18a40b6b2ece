#!/usr/bin/env bash
# One GPU training job as run through the device tool: train PRESET for at
# most SECONDS (SIGTERM then writes a checkpoint), export the policy and copy
# the logs to OUT. Usage: train_and_export.sh PRESET SECONDS OUT [overrides]
# With RESUME=1 it continues the checkpoint left in runs/PRESET by an earlier
# call on the same (still warm) machine instead of starting afresh.
set -uo pipefail
preset=$1; seconds=$2; out=$3; shift 3
export JAX_DEFAULT_MATMUL_PRECISION=highest
export XLA_FLAGS="${XLA_FLAGS:-} --xla_gpu_triton_gemm_any=true"
work=runs/$preset
resume=()
if [[ "${RESUME:-0}" == 1 ]]; then resume=(--resume); else rm -rf "$work"; fi
timeout -s TERM "$seconds" python -m quadchair.train --config="$preset" \
  --workdir "$work" --no-progress "${resume[@]}" "$@" 2>&1 | tee "$out/train_$preset.log" \
  | grep -v -E "^\s*$" | tail -n 5
python -m quadchair.export "$work" "$out/policy_$preset"
cp "$work/metrics.jsonl" "$out/metrics_$preset.jsonl"
cp "$work/summary.json" "$out/summary_$preset.json" 2>/dev/null || true
tar -C "$out" -czf "$out/policy_$preset.tgz" "policy_$preset" && rm -rf "$out/policy_$preset"
