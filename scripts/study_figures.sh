#!/usr/bin/env bash
# Tables and figures of the study's four simple-shear runs for docs/results.md, from their logs
# alone (no re-run). Run the specimen and the four scenes first (see README, "Simple shear").
#   scripts/study_figures.sh [RUNS_DIR]     (default runs)
set -euo pipefail
cd "$(dirname "$0")/.."
runs="${1:-runs}"
cargo build --release --quiet --bin analyze
bin=target/release/analyze
for s in 200 400; do for c in crushable uncrushable; do
  "$bin" "$runs/shear_${s}kpa_${c}" > /dev/null
done; done
"$bin" figures "$runs"/shear_200kpa_crushable "$runs"/shear_200kpa_uncrushable \
  "$runs"/shear_400kpa_crushable "$runs"/shear_400kpa_uncrushable -o docs/figures/study
