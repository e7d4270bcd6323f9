#!/usr/bin/env bash
# Regenerates results/identify/ (the README's "Identifying your own record"); run from the
# repository root with the package installed.
set -euo pipefail
python results/identify/make_record.py
args=(results/identify/record.csv --decimate 5 --orders 2:40:2 --uncertainty 200)
mstd-bench identify "${args[@]}" --plot results/identify/stabilisation.png \
  > results/identify/identify.txt
mstd-bench identify "${args[@]}" --format json > results/identify/identify.json
mstd-bench identify "${args[@]}" --format csv > results/identify/modes.csv
