#!/usr/bin/env bash
# Trains the ascent and descent presets side by side on one GPU for at most
# SECONDS each (two processes, each limited to 45 % of the GPU memory), then
# exports both policies to OUT. Usage: train_both.sh SECONDS OUT [overrides]
set -uo pipefail
seconds=$1; out=$2; shift 2
export XLA_PYTHON_CLIENT_MEM_FRACTION=0.45
here=$(dirname "$0")
bash "$here/train_and_export.sh" ascent "$seconds" "$out" "$@" > "$out/ascent.out" 2>&1 &
bash "$here/train_and_export.sh" descent "$seconds" "$out" "$@" > "$out/descent.out" 2>&1 &
wait
tail -n 3 "$out/ascent.out" "$out/descent.out"
