#!/usr/bin/env bash
# Runs every fuzz target for SECONDS each, one after another in a single process (what
# -jobs=1 means, without libFuzzer's redirect of the output to fuzz-0.log), and fails if
# any finds a crash. Extra arguments go to libFuzzer, e.g. `fuzz/run.sh 600 -runs=10000000`.
# Targets to run can be picked with FUZZ_TARGETS="bvh journal".
#
# Builds with `cargo +nightly fuzz` into a target directory under ~/.cache (reused between
# runs); each target's growing corpus and any crash artifacts are kept under
# ~/.cache/bevy_mocap-fuzz/, seeded from the committed fuzz/seeds/<target>/.
set -euo pipefail
if [ $# -lt 1 ]; then
    echo "usage: fuzz/run.sh SECONDS [libFuzzer options...]" >&2
    exit 2
fi
seconds="$1"
shift
# The flags .cargo-env.sh exports for the main workspace (mold linker) are not used here:
# cargo fuzz adds its own (sanitizer, coverage), and these are the ones measured.
unset RUSTFLAGS CARGO_TARGET_X86_64_UNKNOWN_LINUX_GNU_LINKER CARGO_TARGET_DIR
here="$(cd "$(dirname "$0")" && pwd)"
cd "$here"
target_dir="${FUZZ_TARGET_DIR:-$HOME/.cache/bevy_mocap-fuzz-target}"
work="${FUZZ_WORK_DIR:-$HOME/.cache/bevy_mocap-fuzz}"
targets="${FUZZ_TARGETS:-$(cargo +nightly fuzz list)}"
# One build of every target (cargo fuzz build takes at most one name).
cargo +nightly fuzz build --target-dir "$target_dir" 2>&1 | grep -v "^\s*Compiling" || true
failed=()
for t in $targets; do
    mkdir -p "$work/corpus/$t" "$work/artifacts/$t"
    echo "== $t: ${seconds}s"
    if ! cargo +nightly fuzz run --target-dir "$target_dir" "$t" \
        "$work/corpus/$t" "seeds/$t" -- \
        -max_total_time="$seconds" -print_final_stats=1 \
        -rss_limit_mb=2048 -max_len=65536 -timeout=20 \
        -artifact_prefix="$work/artifacts/$t/" "$@" 2>&1 | tee "$work/$t.log" |
        grep -E "^(Done|stat::number_of_executed_units|stat::peak_rss_mb|==[0-9]+==|SUMMARY|thread '|artifact_prefix|Test unit written)"; then
        :
    fi
    if ! grep -q "^Done " "$work/$t.log"; then
        failed+=("$t")
    fi
done
if [ ${#failed[@]} -gt 0 ]; then
    echo "fuzz targets that failed: ${failed[*]} (artifacts in $work/artifacts/)" >&2
    exit 1
fi
echo "all fuzz targets ran ${seconds}s without a crash"
