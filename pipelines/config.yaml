# crushdem workflow settings (override with `--config key=value` or `--configfile`).
# How to call the binaries: from the checkout through cargo (builds on first use), or an installed
# path on a cluster, e.g. simulate: /opt/crushdem/bin/simulate.
simulate: "cargo run --release --quiet --bin simulate --"
analyze: "cargo run --release --quiet --bin analyze --"
# Everything the workflow writes goes under this folder.
results: "results"
# Threads per simulation (results do not depend on it).
threads: 1
# Every run writes a checkpoint this often (the newest two are kept), so a pre-empted job that
# is submitted again resumes where it was (`simulate --resume`) and logs what it would have.
checkpoint_interval_steps: 20000
# A pre-emption drill for testing the resubmission (0: off): the first attempt of every run stops
# at this step like a pre-empted job; run with `--retries 1` and the retry resumes it.
preemption_drill_step: 0
# The sweep's parameter table (tab-separated): run, scene, specimen_scene, seed, then any scene
# keys as columns (each becomes `--set KEY=VALUE` and a Hive partition `KEY=VALUE`).
sweep_table: "pipelines/sweeps/stress_seed_strength.tsv"
# The study's ensemble: one specimen per seed, the four cases on each.
study_seeds: [2017, 2018, 2019, 2020, 2021]
# Extra KEY=VALUE for every study run, e.g. ["simple_shear.target_shear_strain=0.02"] (CI).
study_set: []
# Single-seed variants (on the first seed), each one change to one case; `run_experiments: false`
# leaves them out.
run_experiments: true
study_experiments:
  consolidation_mu_0p5_400kpa:
    case: 400kpa_crushable
    set: ["simple_shear.consolidation.friction=0.5"]
  insertion_enlarged_400kpa:
    case: 400kpa_crushable
    set: ['breakage.insertion="enlarged"']
  insertion_inscribed_400kpa:
    case: 400kpa_crushable
    set: ['breakage.insertion="inscribed"']
  d_min_12mm_400kpa:
    case: 400kpa_crushable
    set: ["breakage.d_min_break_m=0.012", 'breakage.insertion="enlarged"', "guard.max_overlap_ratio=0.5"]
  rings_16_200kpa:
    case: 200kpa_crushable
    set: ["simple_shear.ring_count=16"]
  chamfer_4mm_200kpa:
    case: 200kpa_crushable
    set: ["simple_shear.ring_end_chamfer_m=0.004"]
# What `results` writes: the report and its figures.
report: "docs/results.md"
report_figures: "docs/figures/study"
