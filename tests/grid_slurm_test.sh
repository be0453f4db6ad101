#!/usr/bin/env bash
# `twosq grid --backend slurm` against a real single-node Slurm that this test starts and stops itself
# (slurmctld + slurmd + munged on localhost; no systemd, no cgroups). Exit 77 (CTest: skipped) with the reason
# where that cannot be: not root, Slurm or munge not installed, or Slurm's ports taken.
#   1. submit a 3-cell grid with --no-wait, cancel one array task at once (scancel), --collect: two cells ok,
#      the cancelled one reported as killed by Slurm, exit code 1;
#   2. run the grid again on Slurm: only the cancelled cell is submitted, exit code 0, and results.csv is
#      byte-identical to the same grid run locally.
# usage: grid_slurm_test.sh TWOSQ_EXE SOURCE_DIR
set -euo pipefail
twosq=$(realpath "$1")
source_dir=$(realpath "$2")
skip() { echo "SKIP: $*"; exit 77; }

[ "$(id -u)" -eq 0 ] || skip "the single-node Slurm needs root (slurmd runs jobs as their users)"
for tool in slurmctld slurmd munged mungekey sbatch squeue scancel scontrol sinfo setpriv; do
  command -v "$tool" > /dev/null || skip "$tool is not installed (scripts/install-deps installs slurm-wlm and munge)"
done
for port in 6817 6818; do
  if (exec 3<> "/dev/tcp/127.0.0.1/$port") 2> /dev/null; then skip "port $port is in use (another Slurm?)"; fi
done

work=$(mktemp -d /tmp/twosq-slurm.XXXXXX)
chmod 0755 "$work"
mkdir -p "$work"/{spool/ctld,spool/d,log,run,munge}
export SLURM_CONF=$work/slurm.conf
pids=()
cleanup() {
  local rc=$?
  for ((i = ${#pids[@]} - 1; i >= 0; i--)); do kill -TERM "${pids[i]}" 2> /dev/null || true; done
  for pid in "${pids[@]}"; do
    for _ in $(seq 50); do kill -0 "$pid" 2> /dev/null || break; sleep 0.1; done
    kill -KILL "$pid" 2> /dev/null || true
  done
  if [ "$rc" -ne 0 ] && [ "$rc" -ne 77 ]; then
    echo "---- FAILED (rc=$rc); logs:" >&2
    tail -n 20 "$work"/log/*.log "$work"/grid*/slurm/*.log 2> /dev/null >&2 || true
  fi
  rm -rf "$work"
  exit "$rc"
}
trap cleanup EXIT

# munge: our own key and socket, nothing from /etc/munge
socket=$work/munge/munge.socket.2
chown munge:munge "$work/munge"
mungekey --create --keyfile="$work/munge/munge.key" --force
chown munge:munge "$work/munge/munge.key"
chmod 0600 "$work/munge/munge.key"
setpriv --reuid=munge --regid=munge --init-groups /usr/sbin/munged --foreground --key-file="$work/munge/munge.key" \
  --socket="$socket" --pid-file="$work/munge/munged.pid" --seed-file="$work/munge/munged.seed" \
  2> "$work/log/munged.log" &
pids+=($!)
for _ in $(seq 100); do [ -S "$socket" ] && break; sleep 0.05; done
[ -S "$socket" ] || { echo "munged did not start" >&2; exit 1; }

host=$(hostname -s)
node_hw=$(slurmd -C | head -n1 | sed "s/^NodeName=[^ ]*//")
cat > "$SLURM_CONF" << EOF
ClusterName=twosq
SlurmctldHost=$host(127.0.0.1)
SlurmUser=root
SlurmdUser=root
SlurmctldPort=6817
SlurmdPort=6818
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$socket
StateSaveLocation=$work/spool/ctld
SlurmdSpoolDir=$work/spool/d
SlurmctldPidFile=$work/run/slurmctld.pid
SlurmdPidFile=$work/run/slurmd.pid
SlurmctldLogFile=$work/log/slurmctld.log
SlurmdLogFile=$work/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
MpiDefault=none
SwitchType=switch/none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
ReturnToService=2
MailProg=/bin/true
SchedulerParameters=batch_sched_delay=0
SlurmdTimeout=30
InactiveLimit=0
KillWait=5
MinJobAge=300
NodeName=$host NodeAddr=127.0.0.1 $node_hw State=UNKNOWN
PartitionName=debug Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF
/usr/sbin/slurmctld -D -f "$SLURM_CONF" > "$work/log/slurmctld.out" 2>&1 &
pids+=($!)
for _ in $(seq 200); do scontrol ping 2> /dev/null | grep -q UP && break; sleep 0.1; done
/usr/sbin/slurmd -D -f "$SLURM_CONF" -N "$host" > "$work/log/slurmd.out" 2>&1 &
pids+=($!)
for _ in $(seq 300); do
  case "$(sinfo -h -n "$host" -o %T 2> /dev/null || true)" in idle*) break ;; esac
  sleep 0.1
done
case "$(sinfo -h -n "$host" -o %T)" in idle*) ;; *) echo "slurmd did not come up" >&2; exit 1 ;; esac

# The grid: three cells of the baseline graph, each a second or two.
cat > "$work/grid.yaml" << EOF
base: $source_dir/configs/graphs/baseline.yaml
grid:
  nodes.area.params.frames: [5, 8, 11]
EOF
cd "$work"
export TWOSQ_REGISTRY_CACHE=

# 1. submit, cancel the last task while it waits for the first two (%1: one at a time), collect.
"$twosq" grid grid.yaml --out grid --backend slurm --no-wait --no-cache 2> submit.txt
job=$(sed -n 's/.*submitted Slurm job array \([0-9]*\) (3 tasks).*/\1/p' submit.txt)
[ -n "$job" ] || { cat submit.txt >&2; echo "no job id in the submission's output" >&2; exit 1; }
scancel "${job}_2"
rc=0
"$twosq" grid grid.yaml --out grid --collect --no-cache > collect.txt 2>&1 || rc=$?
cat collect.txt
[ "$rc" -eq 1 ] || { echo "collect: exit code $rc, expected 1 (one cell killed)" >&2; exit 1; }
grep -q '^c000,,5,ok,' grid/results.csv
grep -q '^c001,,8,ok,' grid/results.csv
grep -q '^c002,,11,killed,killed by Slurm (CANCELLED' grid/results.csv ||
  { cat grid/results.csv >&2; echo "c002 is not reported as killed by Slurm" >&2; exit 1; }

# 2. again on Slurm: only c002 runs; the table equals a local run's.
"$twosq" grid grid.yaml --out grid --backend slurm --no-cache 2> again.txt
grep -q '1 to run, 2 done before' again.txt || { cat again.txt >&2; exit 1; }
grep -q 'submitted Slurm job array [0-9]* (1 tasks)' again.txt || { cat again.txt >&2; exit 1; }
"$twosq" grid grid.yaml --out local --no-cache 2> /dev/null
cmp grid/results.csv local/results.csv
echo "PASS: Slurm job arrays, a cancelled task reported and rerun, results equal to a local run's"
