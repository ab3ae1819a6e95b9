#!/bin/bash
# The dt study at sigma/mu = 0.7 on the lab scene with the energy ledger (issue 17, session 14):
# the two fills that flowed in session 8 (seeds 3 and 4), dt rungs on their beds.
cd /work/main
runs/study-dt-0.7-energy/bin/hopperdem-ledger study error-vs-time assets/scenes/lab.toml --set psd.sigma_over_mu=0.7 \
    --set discharge.stop_fraction=0.5 --set simulation.energy_ledger=true --groups dt --first-seed 3 --seeds 2 --threads 1 \
    --out runs/study-dt-0.7-energy/out
