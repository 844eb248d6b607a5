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
# Every figure (with each run's snapshots and roses) into $runs/figures; the charts, one snapshot
# and one rose are copied into docs.
"$bin" figures "$runs"/shear_200kpa_crushable "$runs"/shear_200kpa_uncrushable \
  "$runs"/shear_400kpa_crushable "$runs"/shear_400kpa_uncrushable -o "$runs/figures"
mkdir -p docs/figures/study
for f in stress_ratio volumetric_strain relative_breakage particle_count psd normal_force anisotropy force_chains \
  shear_400kpa_crushable_snapshot_gamma_0p198 shear_400kpa_crushable_rose_143; do
  cp "$runs/figures/$f.png" docs/figures/study/
done
"$bin" events "$runs"/shear_400kpa_crushable --event 20 -o "$runs/event_20" > docs/figures/study/event_20.txt
cp "$runs/event_20/neighbourhood.png" docs/figures/study/event_20_neighbourhood.png
cp "$runs/event_20/event_history.png" docs/figures/study/event_20_history.png
python3 scripts/analysis_stats.py "$runs"
