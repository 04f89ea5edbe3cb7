# Tiny sizes for CI: one seed, short demonstrations (conf/budget/ci.yaml).
cores: 2
printshellcmds: true
show-failed-logs: true
rerun-incomplete: true
latency-wait: 5
config:
  - 'overrides=["budget=ci"]'
default-resources:
  mem_mb: 2000
  runtime: 10
