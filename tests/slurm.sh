#!/usr/bin/env bash
# A sweep on a real Slurm: a single-node cluster on localhost (Debian's slurm-wlm and munge,
# installed if missing and started here, stopped at the end), the array script that
# `spg sweep slurm` writes submitted with `sbatch --wait`, then its merge job; the merged table
# must equal a local run's, row for row (every column but the wall time).
#
# Usage: tests/slurm.sh [PATH/TO/spg]   (default: target/release/spg; run as root)
set -euo pipefail
cd "$(dirname "$0")/.."
repo=$(pwd)
spg=$(realpath "${1:-target/release/spg}")
[ -x "$spg" ] || { echo "slurm test: no spg program at $spg (build it first)" >&2; exit 1; }

if ! command -v slurmctld >/dev/null || ! command -v munged >/dev/null; then
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq slurm-wlm munge >/dev/null
fi

work=$(mktemp -d /tmp/spg-slurm.XXXXXX)
pids=()
cleanup() {
    for pid in "${pids[@]}"; do kill "$pid" 2>/dev/null || true; done
    sleep 1
    for pid in "${pids[@]}"; do kill -9 "$pid" 2>/dev/null || true; done
    rm -rf "$work"
}
trap cleanup EXIT

# munge: a key, its run folder, the daemon (ours, by PID).
if [ ! -s /etc/munge/munge.key ]; then
    mkdir -p /etc/munge
    dd if=/dev/urandom of=/etc/munge/munge.key bs=1024 count=1 status=none
    chown munge:munge /etc/munge/munge.key
    chmod 400 /etc/munge/munge.key
fi
mkdir -p /run/munge /var/log/munge /var/lib/munge
chown munge:munge /run/munge /var/log/munge /var/lib/munge
if ! munge -n 2>/dev/null | unmunge >/dev/null 2>&1; then
    # Its PID file where the munge user may write.
    munge_pid=/run/munge/spg-test-munged.pid
    rm -f "$munge_pid"
    runuser -u munge -- munged --pid-file="$munge_pid"
    for _ in $(seq 50); do [ -s "$munge_pid" ] && break; sleep 0.1; done
    pids+=("$(cat "$munge_pid")")
fi
munge -n | unmunge | grep -q Success

# slurm: one node (this host), everything under $work.
host=$(hostname -s)
cpus=$(nproc)
mkdir -p "$work/state" "$work/spool" "$work/log"
export SLURM_CONF="$work/slurm.conf"
cat > "$SLURM_CONF" <<EOF
ClusterName=spg-test
SlurmctldHost=$host
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
MpiDefault=none
JobAcctGatherType=jobacct_gather/none
ReturnToService=2
StateSaveLocation=$work/state
SlurmdSpoolDir=$work/spool
SlurmctldPidFile=$work/slurmctld.pid
SlurmdPidFile=$work/slurmd.pid
SlurmctldLogFile=$work/log/slurmctld.log
SlurmdLogFile=$work/log/slurmd.log
NodeName=$host CPUs=$cpus State=UNKNOWN
PartitionName=test Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF
slurmctld -f "$SLURM_CONF"
for _ in $(seq 50); do [ -s "$work/slurmctld.pid" ] && break; sleep 0.1; done
pids+=("$(cat "$work/slurmctld.pid")")
slurmd -f "$SLURM_CONF"
for _ in $(seq 50); do [ -s "$work/slurmd.pid" ] && break; sleep 0.1; done
pids+=("$(cat "$work/slurmd.pid")")
for _ in $(seq 60); do
    sinfo -h -o %t 2>/dev/null | grep -qx idle && break
    sleep 0.5
done
sinfo -h -o %t | grep -qx idle || { echo "slurm test: the node never came up" >&2; cat "$work/log/"*.log >&2; exit 1; }

# A sweep of 6 points (Table I c, 3 s each), 3 shards.
cat > "$work/sweep.toml" <<EOF
description = "slurm test"
base = "$repo/scenes/table1_c.toml"
metrics = ["fallbacks", "estimate_error_rms", "tasks.wrench.rms_error.0", "max_penetration"]
[[axes]]
key = "robot.stiffness"
values = [150.0, 200.0, 250.0]
[[axes]]
key = "obstacles.table.friction"
values = [0.2, 0.4]
[[axes]]
key = "run.duration"
values = [3.0]
EOF
"$spg" sweep slurm "$work/sweep.toml" --shards 3 --out "$work/cluster" --spg "$spg"
sbatch --wait "$work/cluster/slurm/array.sbatch"
sbatch --wait "$work/cluster/slurm/merge.sbatch"
"$spg" sweep "$work/sweep.toml" --out "$work/local" --quiet

python3 - "$work/local/results.csv" "$work/cluster/merged/results.csv" <<'EOF'
import csv, sys
def rows(path):
    with open(path, newline="") as f:
        r = list(csv.reader(f))
    wall = r[0].index("wall_seconds")
    body = sorted(r[1:], key=lambda row: int(row[0]))
    return r[0], [[v for k, v in enumerate(row) if k != wall] for row in body]
(h1, local), (h2, cluster) = rows(sys.argv[1]), rows(sys.argv[2])
assert h1 == h2, (h1, h2)
assert len(local) == 6, f"{len(local)} local rows"
assert local == cluster, f"the merged table differs from the local run:\n{local}\n{cluster}"
assert all(row[-1] == "ok" for row in local), local
print(f"slurm test: {len(cluster)} points through a 3-task job array and its merge equal the local run")
EOF
