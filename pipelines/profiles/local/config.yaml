# snakemake -s pipelines/Snakefile --profile pipelines/profiles/local
cores: 2
keep-going: true
printshellcmds: true
