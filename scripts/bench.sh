#!/usr/bin/env bash
# npm run bench: timings, not tests (docs/benchmarks.md). Native ingest and mapping, native
# planning against the `pathfinding` crate, grounding, the motor loop per frame with the soak and
# the engine's start, the release wasm's size and start, then the same in wasm in headless Chromium.
# Times vary on shared machines: compare figures from the same run.
#
# TOUVIGATION_SOAK_MIN: simulated minutes of the soak, natively and in wasm (default 30, about
# 5 + 6 minutes of wall time; 0 skips it for a quick run of the rest).
set -euo pipefail
cd "$(dirname "$0")/.."

export TOUVIGATION_SOAK_MIN="${TOUVIGATION_SOAK_MIN:-30}"
# The release package for the size and start figures: built as scripts/build.sh builds pkg/,
# into a folder of its own so pkg/ is left alone.
bench_pkg="${TMPDIR:-/tmp}/touvigation-bench-pkg"

step() { printf '\n=== %s\n' "$*"; }

step "native: ingest and mapping, default session (cargo bench --bench ingest)"
cargo bench --bench ingest

step "native: ingest and mapping, l1-short (the session the wasm bench uses)"
cargo bench --bench ingest -- "$PWD/fixtures/sessions/l1-short.mcap"

step "native: A* vs pathfinding on Moving AI, string pulling, L2 plan (cargo bench --bench plan)"
cargo bench --bench plan

step "native: grounding with 50 entities in view (cargo bench --bench grounding)"
cargo bench --bench grounding

step "native: motor loop per 60 Hz frame by stage, Engine::new, soak of $TOUVIGATION_SOAK_MIN simulated minutes (cargo bench --bench frame)"
cargo bench --bench frame

step "wasm size and start: release package as scripts/build.sh builds it, into $bench_pkg"
wasm-pack build engine --target web --out-dir "$bench_pkg" --release --no-pack
wasm="$bench_pkg/touvigation_bg.wasm"
echo "wasm size: $(wc -c < "$wasm") B raw, $(gzip -9 -c "$wasm" | wc -c) B gzip -9 ($wasm)"
node scripts/bench_wasm_start.mjs "$bench_pkg"

step "wasm in headless Chromium (engine/tests/wasm_bench.rs, --features bench-wasm)"
# Tests without wasm_bindgen_test_configure! run under Node by default; this selects the browser.
# --nocapture after -- makes the runner print console_log! output of passing tests.
# The soak keeps the page busy for minutes: the runner's 20 s page timeout is raised.
WASM_BINDGEN_TEST_TIMEOUT="${WASM_BINDGEN_TEST_TIMEOUT:-3600}" WASM_BINDGEN_USE_BROWSER=1 wasm-pack test --release --headless --chrome --chromedriver /usr/bin/chromedriver \
  engine --features bench-wasm --test wasm_bench -- --nocapture
