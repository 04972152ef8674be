#!/usr/bin/env bash
# benches/baseline.sh REV BENCH [FILTER] [ROUNDS]: criterion bench BENCH as built at git revision
# REV against the working tree's, interleaved: both are built (REV in a temporary git worktree,
# sharing the target folder and so the dependency build), then run ROUNDS times each (default 3),
# old and new in turn, each run saved as a criterion baseline (`rev`, `now`). Prints, per
# benchmark id matching FILTER (criterion's regular expression), the median of every run and the
# ratio now / REV of the medians. The benches' own output goes to a log, named at the end.
# Machines here are noisy: read the ratio beside the spread of the rounds.
set -euo pipefail
if [[ $# -lt 2 ]]; then
    echo "usage: benches/baseline.sh REV BENCH [FILTER] [ROUNDS]" >&2
    exit 2
fi
rev=$1
bench=$2
filter=${3:-}
rounds=${4:-3}
root=$(git rev-parse --show-toplevel)
cd "$root"
commit=$(git rev-parse --verify "$rev^{commit}")
work=$(mktemp -d)
trap 'git worktree remove --force "$work/tree" >/dev/null 2>&1 || true; rm -rf "$work"' EXIT
git worktree add --detach "$work/tree" "$commit" >/dev/null
export CARGO_TARGET_DIR="$root/target"

# The bench binary `cargo bench --no-run` builds in folder $1.
binary() {
    (cd "$1" && cargo bench --locked --bench "$bench" --no-run --message-format=json 2>/dev/null) |
        python3 -c '
import json, sys
for line in sys.stdin:
    m = json.loads(line)
    if m.get("reason") == "compiler-artifact" and m.get("executable") and "bench" in m["target"]["kind"]:
        print(m["executable"])' | tail -1
}
old=$(binary "$work/tree")
# The two trees' crates share their names and places, so their artifacts share their names in the
# one target folder, and cargo, comparing times, would take the revision's build for the working
# tree's: the working tree's sources are touched to be built again (and after the run, as well,
# so that the next build of the working tree is its own).
touch_tree() { find "$root/crates" "$root/benches" "$root/tests" -name '*.rs' -exec touch {} +; }
touch_tree
trap 'touch_tree; git worktree remove --force "$work/tree" >/dev/null 2>&1 || true; rm -rf "$work"' EXIT
new=$(binary "$root")
[[ -x "$old" && -x "$new" ]] || { echo "baseline.sh: could not build bench '$bench' at both revisions" >&2; exit 1; }
echo "bench $bench: ${commit:0:10} ($old) against the working tree ($new), $rounds rounds"

results="$work/medians.csv"
log="$root/target/baseline-$bench.log"
: >"$log"
for round in $(seq 1 "$rounds"); do
    for side in rev now; do
        exe=$old
        [[ $side == now ]] && exe=$new
        (cd "$root" && "$exe" --bench --save-baseline "$side" ${filter:+"$filter"} >>"$log" 2>&1)
        # Every benchmark's median of this run, from criterion's estimates.
        find "$CARGO_TARGET_DIR/criterion" -path "*/$side/estimates.json" | while read -r f; do
            id=${f#"$CARGO_TARGET_DIR/criterion/"}
            id=${id%"/$side/estimates.json"}
            python3 -c 'import json,sys; print(sys.argv[1], sys.argv[2], sys.argv[3], json.load(open(sys.argv[4]))["median"]["point_estimate"])' \
                "$round" "$side" "$id" "$f" >>"$results"
        done
    done
done
python3 - "$results" "$filter" <<'PY'
import collections, re, statistics, sys
runs = collections.defaultdict(lambda: collections.defaultdict(dict))
for line in open(sys.argv[1]):
    rnd, side, bench_id, ns = line.split()
    runs[bench_id][side][rnd] = float(ns)
for bench_id in sorted(runs):
    if sys.argv[2] and not re.search(sys.argv[2], bench_id):
        continue
    r, n = runs[bench_id]["rev"], runs[bench_id]["now"]
    if not r or not n:
        continue
    fmt = lambda d: " ".join(f"{d[k] / 1e3:.2f}" for k in sorted(d))
    ratio = statistics.median(n.values()) / statistics.median(r.values())
    print(f"{bench_id}: rev {fmt(r)} µs, now {fmt(n)} µs: now / rev = {ratio:.3f}")
PY
echo "the benches' output: $log"
