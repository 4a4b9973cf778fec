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
  # -malloc_limit_mb above the RSS limit: the mcap crate reserves a string's claimed
  # (u32) length before reading it (address space that is never touched: see
  # fuzz/regressions/mcap_reader/); RSS stays the real limit.
  cargo fuzz run "$t" "$work" "corpus/$t" -- \
    -max_total_time="$secs" -rss_limit_mb=2048 -malloc_limit_mb=8192 -max_len=65536 \
    -timeout=20 -artifact_prefix="artifacts/$t/" > "../target/fuzz-$t.log" 2>&1 || echo "   $t: FOUND A CRASH (see artifacts/$t/)"
  grep -E "ERROR|SUMMARY" "../target/fuzz-$t.log" | head -3 || true
  grep -E "^#[0-9]+" "../target/fuzz-$t.log" | tail -1 || true
  echo "   corpus: $(ls "$work" | wc -l) inputs"
done
