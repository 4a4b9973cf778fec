#!/usr/bin/env bash
# Every test: the Rust workspace, then the Python suites (the official `mcap` and
# `mcap-ros2-support` readers against `track`), in a venv under target/ created on
# first use.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo test --release --workspace
venv=target/venv
if [ ! -x "$venv/bin/python" ]; then
    python3 -m venv "$venv"
fi
"$venv/bin/pip" install -q --disable-pip-version-check -r tests/python/requirements.txt
TRACK="$PWD/target/release/track" "$venv/bin/python" -m pytest -q tests/python
