#!/usr/bin/env bash
# Runs each fuzz target for a bounded time: fuzz/run.sh [SECONDS] [TARGET ...]
# (default 60 s each, every target). Needs cargo-fuzz (`cargo install cargo-fuzz`);
# on a stable toolchain RUSTC_BOOTSTRAP=1 lets it use the sanitizer flags.
# New corpus entries go to target/fuzz-corpus/<target> (the kept corpus in
# fuzz/corpus/ is read, not grown); crashes to fuzz/artifacts/<target>/.
# Copy a crash into fuzz/regressions/<target>/ and tests/hostile.rs replays it.
set -euo pipefail
cd "$(dirname "$0")"
secs="${1:-60}"
shift || true
targets=("$@")
if [ ${#targets[@]} -eq 0 ]; then targets=(mcap_reader folder_reader urdf track); fi
export RUSTC_BOOTSTRAP=1
for t in "${targets[@]}"; do
  work="../target/fuzz-corpus/$t"
  mkdir -p "$work" "artifacts/$t"
  echo "== $t for ${secs}s"
  cargo fuzz run "$t" "$work" "corpus/$t" -- \
    -max_total_time="$secs" -rss_limit_mb=2048 -max_len=65536 -timeout=20 \
    -artifact_prefix="artifacts/$t/" 2>&1 | tee "../target/fuzz-$t.log" | grep -E "^#[0-9]+ +(DONE|NEW)|ERROR|panicked|SUMMARY" | tail -3
  grep -E "^#[0-9]+ +DONE|Done [0-9]+ runs" "../target/fuzz-$t.log" | tail -1 || true
done
