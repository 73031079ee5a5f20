#!/usr/bin/env bash
# npm run bench: timings, not tests (docs/benchmarks.md). Native ingest and mapping, native
# planning against the `pathfinding` crate, then mapping and planning in wasm in headless Chromium.
# Times vary on shared machines: compare figures from the same run.
set -euo pipefail
cd "$(dirname "$0")/.."

step() { printf '\n=== %s\n' "$*"; }

step "native: ingest and mapping, default session (cargo bench --bench ingest)"
cargo bench --bench ingest

step "native: ingest and mapping, l1-short (the session the wasm bench uses)"
cargo bench --bench ingest -- "$PWD/fixtures/sessions/l1-short.mcap"

step "native: A* vs pathfinding on Moving AI, string pulling, L2 plan (cargo bench --bench plan)"
cargo bench --bench plan

step "native: grounding with 50 entities in view (cargo bench --bench grounding)"
cargo bench --bench grounding

step "wasm in headless Chromium (engine/tests/wasm_bench.rs, --features bench-wasm)"
# Tests without wasm_bindgen_test_configure! run under Node by default; this selects the browser.
# --nocapture after -- makes the runner print console_log! output of passing tests.
WASM_BINDGEN_USE_BROWSER=1 wasm-pack test --release --headless --chrome --chromedriver /usr/bin/chromedriver \
  engine --features bench-wasm --test wasm_bench -- --nocapture
