#!/usr/bin/env bash
# The recordings as the rerun CLI of the pip package sees them (an extra check beside the
# workspace's own tests, which need no Python): a scene run streamed to `spg serve`, then
# `rerun rrd verify` on the file the run wrote, its blueprint and the file the server saved.
#
# Usage: tests/rerun_cli.sh [PATH/TO/spg] [PATH/TO/rerun]
#        (defaults: target/release/spg, `rerun` on PATH — `pip install rerun-sdk==0.36.3`)
set -euo pipefail
cd "$(dirname "$0")/.."
spg=$(realpath "${1:-target/release/spg}")
rerun=${2:-rerun}
[ -x "$spg" ] || { echo "rerun CLI check: no spg program at $spg (build it first)" >&2; exit 1; }
version=$("$rerun" --version 2>/dev/null || true)
[[ "$version" == *" 0.36.3 "* ]] \
    || { echo "rerun CLI check: $rerun is not rerun 0.36.3 ($version)" >&2; exit 1; }

work=$(mktemp -d /tmp/spg-rerun.XXXXXX)
server=""
cleanup() {
    [ -n "$server" ] && kill "$server" 2>/dev/null || true
    rm -rf "$work"
}
trap cleanup EXIT

"$spg" serve --save "$work/received.rrd" --port 0 > "$work/serve.log" &
server=$!
for _ in $(seq 100); do
    url=$(grep -o 'rerun+http://[^ ]*' "$work/serve.log" || true)
    [ -n "$url" ] && break
    sleep 0.1
done
[ -n "$url" ] || { echo "rerun CLI check: spg serve did not start" >&2; exit 1; }

"$spg" run scenes/table1_c.toml --duration 4 --out "$work/out" --quiet --connect "$url" \
    | grep "live viewer"
sleep 1
kill -TERM "$server"
wait "$server"
server=""
cat "$work/serve.log"
"$rerun" rrd verify --check-footers false "$work/out/table1_c.rrd" "$work/out/table1_c.rbl"
"$rerun" rrd verify "$work/received.rrd"
echo "rerun CLI check: passed"
