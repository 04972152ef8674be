#!/usr/bin/env bash
# README's two commands, in order, as a new user runs them: `cargo run --release`, then the test
# command. The second must compile no dependency the first compiled (the workspace Cargo.toml
# aligns the features for that); on a clean target this is the whole check, on a warm one it
# sees only what either rebuilt. Prints each build's crate count.
set -euo pipefail
cd "$(dirname "$0")/.."
run_log=$(mktemp)
test_log=$(mktemp)
trap 'rm -f "$run_log" "$test_log"' EXIT

export CARGO_TERM_COLOR=never
start=$(date +%s)
cargo run --release --locked 2>&1 | tee "$run_log"
echo "two commands: cargo run --release took $(( $(date +%s) - start )) s, compiling $(grep -c '^ *Compiling ' "$run_log" || true) crates"
start=$(date +%s)
cargo test --workspace --release --locked 2>&1 | tee "$test_log"
echo "two commands: cargo test took $(( $(date +%s) - start )) s, compiling $(grep -c '^ *Compiling ' "$test_log" || true) crates"

# `Compiling NAME vVERSION`: the registry's crates, not the workspace's (path = (…/crates/…)).
compiled() { grep -E '^ *Compiling ' "$1" | grep -v '(/' | awk '{print $2" "$3}' | sort -u; }
# The program's own dependencies (normal ones: a build script's dependency compiled for the
# host, e.g. walkdir, is another unit than the same crate compiled into criterion).
program() { cargo tree -p spg-cli -e normal --prefix none --locked | awk '{print $1" "$2}' | sort -u; }
twice=$(comm -12 <(comm -12 <(compiled "$run_log") <(program)) <(compiled "$test_log"))
if [[ -n "$twice" ]]; then
    echo "two commands: the test command compiled again what cargo run had compiled:" >&2
    echo "$twice" >&2
    exit 1
fi
echo "two commands: no dependency compiled twice"
