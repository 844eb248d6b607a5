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
