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

# Measured records (results/identify/real/README.md): independent reference modes, the
# identification, and the comparison table of the README.
real=results/identify/real
python $real/reference.py
hammer=($real/hammer.lvm --channels m_1,m_2 --start 100 --stop 8192 --orders 2:40:2
        --uncertainty 100)
mstd-bench identify "${hammer[@]}" --plot $real/hammer.png > $real/hammer.txt
mstd-bench identify "${hammer[@]}" --format csv > $real/hammer_modes.csv
# The same hit with its force as the input: FIR Markov parameters (the record starts at rest),
# the means removed (the sensors' offsets, 0.23 m/s2, are no response to the force).
forced=($real/hammer.lvm --channels F,m_1,m_2 --input F --markov fir --detrend mean
        --stop 8192 --orders 2:40:2)
slab=($real/slab.csv --channels z --excitation ambient --orders 2:40:2)
mstd-bench identify "${forced[@]}" > $real/hammer_forced.txt
mstd-bench identify "${forced[@]}" --format csv > $real/hammer_forced_modes.csv
mstd-bench identify "${slab[@]}" --plot $real/slab.png > $real/slab.txt
mstd-bench identify "${slab[@]}" --format csv > $real/slab_modes.csv
python $real/compare.py
