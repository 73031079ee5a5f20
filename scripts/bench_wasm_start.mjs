// The release wasm package's start in Node (V8, as Chromium): cold WebAssembly.compile (distinct
// bytes each time, since V8 reuses a module compiled from identical bytes), instantiate through
// the package's own glue (initSync), and `new Engine()`. Usage: node scripts/bench_wasm_start.mjs PKG_DIR
import { readFileSync } from 'node:fs';
import { resolve } from 'node:path';
import { pathToFileURL } from 'node:url';

const dir = resolve(process.argv[2] ?? 'pkg');
const bytes = readFileSync(`${dir}/touvigation_bg.wasm`);
const REPEATS = 7;
const NEW_BATCH = 2000;

function leb(n) {
  const out = [];
  do {
    let b = n & 0x7f;
    n >>>= 7;
    if (n) b |= 0x80;
    out.push(b);
  } while (n);
  return out;
}

function withCustomSection(name) {
  const label = new TextEncoder().encode(name);
  const body = [...leb(label.length), ...label];
  return Buffer.concat([bytes, Buffer.from([0, ...leb(body.length), ...body])]);
}

const median = (v) => v.slice().sort((a, b) => a - b)[v.length >> 1];

const compile = [];
let module;
for (let i = 0; i < REPEATS; i++) {
  const distinct = withCustomSection(`touvigation-bench-${i}`);
  const t = performance.now();
  module = await WebAssembly.compile(distinct);
  compile.push(performance.now() - t);
}

const glue = await import(pathToFileURL(`${dir}/touvigation.js`).href);
const t = performance.now();
glue.initSync({ module });
const initMs = performance.now() - t;

const news = [];
for (let r = 0; r < 5; r++) {
  const t0 = performance.now();
  for (let i = 0; i < NEW_BATCH; i++) new glue.Engine().free();
  news.push(((performance.now() - t0) * 1e3) / NEW_BATCH);
}

console.log(
  `node ${process.version} wasm start (${dir}/touvigation_bg.wasm, ${bytes.length} B): ` +
    `WebAssembly.compile median ${median(compile).toFixed(1)} ms (cold, ${REPEATS} times, min ${Math.min(...compile).toFixed(1)}, max ${Math.max(...compile).toFixed(1)}); ` +
    `initSync (instantiate + glue) ${initMs.toFixed(2)} ms; ` +
    `new Engine() + free ${median(news).toFixed(2)} us (mean of ${NEW_BATCH}, median of 5); ` +
    `compile + instantiate + new ${(median(compile) + initMs + median(news) / 1e3).toFixed(1)} ms`,
);
