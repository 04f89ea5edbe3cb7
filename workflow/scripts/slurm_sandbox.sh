#!/usr/bin/env bash
# A throw-away one-node SLURM cluster on this machine, for testing the
# workflow's SLURM path for real (not on a production cluster!).
#
#   bash workflow/scripts/slurm_sandbox.sh start    # installs slurm-wlm + munge as root, starts the daemons
#   eval "$(bash workflow/scripts/slurm_sandbox.sh env)"   # SLURM_CONF and PATH for sbatch/srun/squeue
#   bash workflow/scripts/slurm_sandbox.sh status
#   bash workflow/scripts/slurm_sandbox.sh stop     # stops munged, slurmctld, slurmd by their pids
#
# State lives in $LFD_SLURM_DIR (default /tmp/lfd-slurm). Pitfalls handled
# (found when bringing up this sandbox with snakemake-executor-plugin-slurm 2.x):
# the munge socket dir must be world-executable; the slurm-jobstep plugin strips SLURM_CONF before
# its inner srun, so $S/bin/srun re-exports it; there is no accounting daemon,
# so status must come from squeue (--slurm-status-command squeue).
set -euo pipefail
S="${LFD_SLURM_DIR:-/tmp/lfd-slurm}"
cmd="${1:-status}"

need_root() {
  if [ "$(id -u)" != "0" ]; then
    echo "slurm_sandbox: error: must run as root (it installs Debian packages and starts daemons)" >&2
    exit 1
  fi
}

install_pkgs() {
  if ! command -v slurmctld >/dev/null 2>&1 || ! command -v munged >/dev/null 2>&1; then
    echo "slurm_sandbox: installing Debian packages slurm-wlm and munge"
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq slurm-wlm munge >/dev/null
  fi
}

write_conf() {
  local cpus mem
  cpus=$(nproc)
  mem=$(( $(awk '/MemTotal/ {print $2}' /proc/meminfo) / 1024 * 8 / 10 ))
  cat > "$S/etc/slurm.conf" <<CONF
ClusterName=lfdtest
SlurmctldHost=$(hostname)(127.0.0.1)
SlurmUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$S/munge-run/munge.socket.2
StateSaveLocation=$S/state
SlurmdSpoolDir=$S/spool/slurmd.%n
SlurmctldPidFile=$S/run/slurmctld.pid
SlurmdPidFile=$S/run/slurmd.pid
SlurmctldLogFile=$S/log/slurmctld.log
SlurmdLogFile=$S/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core_Memory
MinJobAge=600
ReturnToService=2
SlurmctldPort=6817
SlurmdPort=6818
NodeName=$(hostname) NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$mem State=UNKNOWN
PartitionName=debug Nodes=$(hostname) Default=YES MaxTime=INFINITE State=UP
CONF
  cat > "$S/bin/srun" <<WRAP
#!/usr/bin/env bash
export SLURM_CONF="$S/etc/slurm.conf"
exec /usr/bin/srun "\$@"
WRAP
  chmod +x "$S/bin/srun"
}

start() {
  need_root
  install_pkgs
  mkdir -p "$S"/{etc,munge,munge-run,state,spool,log,run,bin}
  chown munge:munge "$S/munge" "$S/munge-run"
  chmod 700 "$S/munge"
  chmod 755 "$S/munge-run"
  if [ ! -f "$S/munge/munge.key" ]; then
    dd if=/dev/urandom bs=1 count=1024 of="$S/munge/munge.key" status=none
    chown munge:munge "$S/munge/munge.key"
    chmod 400 "$S/munge/munge.key"
  fi
  write_conf
  if [ ! -f "$S/munge-run/munged.pid" ] || ! kill -0 "$(cat "$S/munge-run/munged.pid")" 2>/dev/null; then
    runuser -u munge -- /usr/sbin/munged --key-file="$S/munge/munge.key" --socket="$S/munge-run/munge.socket.2" \
      --pid-file="$S/munge-run/munged.pid" --log-file="$S/munge/munged.log" --seed-file="$S/munge/munged.seed"
  fi
  export SLURM_CONF="$S/etc/slurm.conf"
  pgrep -f "slurmctld -f $SLURM_CONF" >/dev/null || /usr/sbin/slurmctld -f "$SLURM_CONF"
  pgrep -f "slurmd -f $SLURM_CONF" >/dev/null || /usr/sbin/slurmd -f "$SLURM_CONF"
  for _ in $(seq 1 60); do
    if sinfo -h -o '%T' 2>/dev/null | grep -qE 'idle|mixed|alloc'; then
      echo "slurm_sandbox: cluster up ($S); run: eval \"\$(bash $0 env)\""
      return 0
    fi
    sleep 1
  done
  echo "slurm_sandbox: error: the node did not become idle; see $S/log/" >&2
  sinfo >&2 || true
  exit 1
}

stop() {
  for pidf in "$S/run/slurmd.pid" "$S/run/slurmctld.pid"; do
    [ -f "$pidf" ] && kill "$(cat "$pidf")" 2>/dev/null || true
  done
  sleep 1
  [ -f "$S/munge-run/munged.pid" ] && kill "$(cat "$S/munge-run/munged.pid")" 2>/dev/null || true
  echo "slurm_sandbox: stopped"
}

case "$cmd" in
  start) start ;;
  stop) stop ;;
  env) echo "export SLURM_CONF=$S/etc/slurm.conf PATH=$S/bin:\$PATH" ;;
  status) SLURM_CONF="$S/etc/slurm.conf" sinfo || { echo "slurm_sandbox: not running"; exit 1; } ;;
  *) echo "usage: $0 start|stop|status|env" >&2; exit 2 ;;
esac
