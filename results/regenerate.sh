#!/usr/bin/env bash
# Regenerates everything committed under results/ with the project's own commands; run from the
# repository root with the package installed with its test and oma-peers extras (the peers'
# packages; README "Peers' implementations": PyTorch's CPU wheel first, then
# pip install -e '.[test,oma-peers]'), on a quiet machine (perf measures speed). Each run
# replaces the directory of its study.
set -euo pipefail
export MPLBACKEND=Agg
python - <<'PY' || exit 2
import sys
from bench import peers
missing = sorted({p.pypi for n, p in peers.PEERS.items() if not peers.available(n)})
if missing:
    sys.exit("regenerate.sh needs every peer installed; missing: " + ", ".join(missing)
             + " (pip install -e '.[test,oma-peers]', README \"Peers' implementations\")")
PY
mstd-bench reproduce --force
for name in fig1-10k fig1-hz methods mimo peers peers-ambient asymptotic asymptotic-sigma ambient; do
  mstd-bench run "configs/$name.toml" --force --quiet
done
mstd-bench run configs/smoke.toml --out results/baselines/smoke --force --quiet
mstd-bench suite --force
bash results/identify/analyse.sh
mstd-bench perf --out results/perf
