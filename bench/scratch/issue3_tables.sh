#!/bin/bash
# Markdown tables of the issue-3 campaign (results/issue3): Pistonball-continuous 15 and Swimmer.
cd "$(dirname "$0")/../.."
S=".venv/bin/python -m decomarl.summarise --markdown"
R=results/issue3/sacred
echo "### JAD3"; $S $R/pistonball_continuous/jad3 --group-by actor_update
for a in facmac iql_continuous maddpg td3; do echo; echo "### $a"; $S $R/pistonball_continuous/$a; done
for e in swimmer swimmer_10x2; do for a in jad3 facmac; do
  [ -d $R/$e/$a ] && { echo; echo "### $e $a"; $S $R/$e/$a --threshold 1e9; }
done; done
