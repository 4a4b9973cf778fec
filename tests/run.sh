#!/usr/bin/env bash
# Every test: the Rust workspace, then Python: the package installed with pip into a
# fresh venv under target/ and its pytest suite, the stub checked with
# mypy.stubtest, the MCAP tests with the official `mcap` readers, and the example.
set -euo pipefail
cd "$(dirname "$0")/.."
root="$PWD"
# One target directory for cargo, the wheel's build and the binaries the Python tests
# run: CARGO_TARGET_DIR if set (a target shared between clones), else ./target.
target="${CARGO_TARGET_DIR:-$root/target}"
export CARGO_TARGET_DIR="$target"
cargo test --release --workspace
# The criterion benchmarks and the timing examples are not run here (speed is
# measured, not asserted), but they must build.
cargo build --release -p geoskel-benches --benches --examples

echo "== Python: a fresh venv, pip install ./crates/geoskel-py"
venv="$root/target/venv"
rm -rf "$venv"
python3 -m venv "$venv"
py="$venv/bin/python"
"$py" -m pip install -q --disable-pip-version-check -r tests/python/requirements.txt
# The wheel's build reuses the same target directory (one cargo profile).
"$py" -m pip install -q --disable-pip-version-check ./crates/geoskel-py
# The manylinux wheel, as a release would publish it.
"$venv/bin/maturin" build --release -q -m crates/geoskel-py/Cargo.toml -o target/wheels
ls target/wheels/geoskel-*-cp39-abi3-manylinux*.whl

echo "== Python: tests"
export TRACK="$target/release/track"
(cd /tmp && "$py" -m mypy.stubtest geoskel)
"$py" -m pytest -q crates/geoskel-py/tests tests/python
"$py" crates/geoskel-py/examples/track_and_plot.py --out target/joints.png
"$py" crates/geoskel-py/examples/overhead.py
