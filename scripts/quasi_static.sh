#!/usr/bin/env bash
# Quasi-static evidence for the simple shear (issue: halving the shear speed must change the
# τ/σ_y and ε_v curves by less than their seed-to-seed scatter). The small scene, five specimen
# seeds, sheared to γ = 20 % at its speed (I ≈ 7.4e-4) and at half of it:
#   scripts/quasi_static.sh [RUNS_DIR]      (default runs/quasi_static; about 5 minutes on 2 cores)
# then: python3 scripts/quasi_static_compare.py RUNS_DIR
#       cargo run --release --bin analyze -- figures RUNS_DIR/seed*_v* -o docs/figures/quasi_static
set -euo pipefail
cd "$(dirname "$0")/.."
out="${1:-runs/quasi_static}"
cargo build --release --quiet --bin simulate --bin analyze
bin=target/release/simulate
speed=0.0675
half=$(python3 -c "print($speed / 2)")
for seed in 1 2 3 4 5; do
  spec="$out/specimen_seed$seed"
  "$bin" --quiet --force -o "$spec" --seed "$seed" examples/shear_small_specimen.toml > /dev/null
  for v in "$speed" "$half"; do
    "$bin" --quiet --force -o "$out/seed${seed}_v$v" --seed "$seed" examples/shear_small.toml \
      --set "particles.specimen=\"$(pwd)/$spec/specimen.parquet\"" \
      --set simple_shear.target_shear_strain=0.20 --set "simple_shear.shear_speed_m_s=$v" \
      --set output.particles.interval_steps=200000 --set output.contacts.interval_steps=200000 > /dev/null
    target/release/analyze "$out/seed${seed}_v$v" > /dev/null
  done
done
echo "runs in $out"
