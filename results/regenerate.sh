#!/usr/bin/env bash
# Regenerates everything committed under results/ with the project's own commands; run from the
# repository root with the package installed with its test extra (the peers' packages), on a
# quiet machine (perf measures speed). Each run replaces the directory of its study.
set -euo pipefail
export MPLBACKEND=Agg
mstd-bench reproduce --force
for name in fig1-10k fig1-hz methods mimo peers asymptotic asymptotic-sigma ambient; do
  mstd-bench run "configs/$name.toml" --force --quiet
done
mstd-bench run configs/smoke.toml --out results/baselines/smoke --force --quiet
mstd-bench suite --force
bash results/identify/analyse.sh
mstd-bench perf --out results/perf
