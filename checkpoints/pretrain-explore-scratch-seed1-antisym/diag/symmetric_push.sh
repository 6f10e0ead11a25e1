#!/bin/bash
# Straight behind (0 deg) and straight in front (180 deg), 1 s pushes of 100-200 N from `pushstep push`'s start
# (the neutral stance without joint noise: a left-right symmetric state, so the policy itself must break the tie).
# usage (from the repository root): bash checkpoints/pretrain-explore-scratch-seed1-antisym/diag/symmetric_push.sh POLICY
P=${1:-policies/pretrain.pt}
tmp=$(mktemp)
for A in 0 180; do
  line="$A deg:"
  for F in 100 120 140 160 180 200; do
    .venv/bin/pushstep push --policy "$P" --force $F --angle $A --json "$tmp" > /dev/null 2>&1 || { echo "push failed"; exit 1; }
    line="$line $(.venv/bin/python -c "import json; d = json.load(open('$tmp')); print(f\"${F}N {'fell' if d['fell'] else 'ok'}/{d['steps']}\")")"
  done
  echo "$line"
done
rm -f "$tmp"
