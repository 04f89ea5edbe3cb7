# Local execution on this machine (found automatically through ./profiles).
cores: 2
printshellcmds: true
show-failed-logs: true
rerun-incomplete: true
latency-wait: 5
keep-going: false
default-resources:
  mem_mb: 2000
  runtime: 30
