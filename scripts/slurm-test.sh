#!/usr/bin/env bash
# Tests the Slurm deployment for real: starts a one-node Slurm cluster on
# this machine (Debian's slurm-wlm and munge, installed when missing), submits
# deploy/slurm/submit.sh (a job array of pass ranges and a dependent merge),
# and checks that the merged image equals a local render bit for bit.
# Needs root (it writes /etc/slurm and starts daemons) and a built
# target/release/simppm.
set -euo pipefail
cd "$(dirname "$0")/.."
bin=$PWD/target/release/simppm
[ -x "$bin" ] || cargo build --release --locked -p simppm
if ! command -v slurmctld >/dev/null 2>&1 || ! command -v munged >/dev/null 2>&1; then
  apt-get update -q && DEBIAN_FRONTEND=noninteractive apt-get install -y -q slurm-wlm munge
fi

host=$(hostname -s)
cpus=$(nproc)
mem=$(( $(awk '/MemTotal/ {print $2}' /proc/meminfo) / 1024 / 2 ))
spool=/tmp/simppm-slurm
mkdir -p "$spool/ctld" "$spool/d" /etc/slurm /run/munge /var/log/munge /var/lib/munge
if [ ! -s /etc/munge/munge.key ]; then
  mkdir -p /etc/munge
  dd if=/dev/urandom of=/etc/munge/munge.key bs=1024 count=1 2>/dev/null
fi
chown -R munge:munge /etc/munge /run/munge /var/log/munge /var/lib/munge 2>/dev/null || true
chmod 400 /etc/munge/munge.key
pgrep -x munged >/dev/null || su -s /bin/sh munge -c "/usr/sbin/munged" || /usr/sbin/munged --force
cat > /etc/slurm/slurm.conf <<CONF
ClusterName=simppm-ci
SlurmctldHost=$host
SlurmUser=root
AuthType=auth/munge
StateSaveLocation=$spool/ctld
SlurmdSpoolDir=$spool/d
SlurmctldPidFile=$spool/slurmctld.pid
SlurmdPidFile=$spool/slurmd.pid
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
ReturnToService=2
SchedulerType=sched/backfill
MpiDefault=none
JobCompType=jobcomp/none
SlurmctldLogFile=$spool/slurmctld.log
SlurmdLogFile=$spool/slurmd.log
NodeName=$host CPUs=$cpus RealMemory=$mem State=UNKNOWN
PartitionName=ci Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF
cleanup() {
  pkill -x slurmd 2>/dev/null || true
  pkill -x slurmctld 2>/dev/null || true
}
trap cleanup EXIT
cleanup
sleep 0.5
slurmctld
slurmd
for _ in $(seq 1 60); do
  if sinfo -h -o '%T' 2>/dev/null | grep -qE 'idle|mixed'; then break; fi
  sleep 1
done
sinfo

work=$(mktemp -d /tmp/simppm-slurm-run.XXXXXX)
opts=(--photons 20000 --seed 5)
merge_job=$(SIMPPM=$bin deploy/slurm/submit.sh 3 8 "$work" scenes/cornell-box/cornell-box.toml -- "${opts[@]}")
echo "submitted; merge job $merge_job"
for _ in $(seq 1 600); do
  state=$(sacct -n -X -j "$merge_job" -o State 2>/dev/null | head -1 | tr -d ' ' || true)
  [ -z "$state" ] && state=$(scontrol show job "$merge_job" 2>/dev/null | sed -n 's/.*JobState=\([A-Z_]*\).*/\1/p')
  case "$state" in
    COMPLETED) break ;;
    FAILED|CANCELLED*|TIMEOUT|NODE_FAIL|OUT_OF_MEMORY)
      echo "merge job $merge_job ended $state" >&2; cat "$work"/*.log >&2; exit 1 ;;
  esac
  [ -f "$work/render.exr" ] && [ -f "$work/render.state" ] && ! squeue -h -j "$merge_job" 2>/dev/null | grep -q . && break
  sleep 1
done
[ -f "$work/render.exr" ] || { echo "no merged image" >&2; cat "$work"/*.log >&2; exit 1; }
"$bin" render scenes/cornell-box/cornell-box.toml "${opts[@]}" --passes 8 --out "$work/local.exr"
if cmp -s "$work/render.exr" "$work/local.exr"; then
  echo "slurm: the merged render of 3 array tasks equals the local render bit for bit"
  echo "slurm: 1 passed, 0 failed"
else
  echo "slurm: merged image differs from the local render" >&2
  echo "slurm: 0 passed, 1 failed"
  exit 1
fi
