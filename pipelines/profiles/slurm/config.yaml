# snakemake -s pipelines/Snakefile --profile pipelines/profiles/slurm
# Needs `pip install snakemake snakemake-executor-plugin-slurm`; adapt the partition and account.
executor: slurm
jobs: 200
latency-wait: 60
keep-going: true
printshellcmds: true
# A job that failed or was pre-empted is submitted again and resumes its run from the newest
# checkpoint (`simulate --resume`; see pipelines/README.md), its log continued exactly.
retries: 2
default-resources:
  slurm_partition: "compute"
  slurm_account: "my_account"
  runtime: 30
  mem_mb: 2000
  cpus_per_task: 1
set-resources:
  specimen:
    runtime: 20
  shear:
    runtime: 120
    mem_mb: 4000
  sweep_shear:
    runtime: 120
    mem_mb: 4000
