#!/usr/bin/env node
// The long fuzz run of the iOS bridge's decoders (web/ios-bridge.js), with the seeded generator
// and properties of tests/fuzz/bridge-gen.mjs (tests/browser/bridge-fuzz.test.mjs runs 100000).
//
//   node scripts/fuzz-bridge.mjs [--iterations N] [--seed S] [--start I]   (default 1000000, seed 1)
//   node scripts/fuzz-bridge.mjs --seed S --show I                         (one case: input and result)
//
// `--seed random` picks one from the clock (and prints it). Prints the iterations, the outcome
// counts (decoded by kind, rejected by reason) and per message type, the elapsed time and the peak
// heapUsed (sampled every 50000 cases); exits 1 on any property violation, printing the seed and
// iteration that reproduce it, 2 on bad arguments.

import util from 'node:util';
import { checkCase, generateCase, runFuzz } from '../tests/fuzz/bridge-gen.mjs';
import { decodeBase64, decodeDepthPayload, decodeHostMessage } from '../web/ios-bridge.js';

const USAGE = 'usage: node scripts/fuzz-bridge.mjs [--iterations N] [--seed S|random] [--start I] [--show I]';

function parseArgs(argv) {
  const opts = { iterations: 1_000_000, seed: 1, start: 0, show: null };
  for (let i = 0; i < argv.length; i++) {
    const [flag, inline] = argv[i].split('=', 2);
    const value = () => inline ?? argv[++i];
    const whole = (name, v) => {
      const n = Number(v);
      if (!Number.isSafeInteger(n) || n < 0) throw new Error(`${name} must be a whole number, not ${v}`);
      return n;
    };
    if (flag === '--iterations') opts.iterations = whole('--iterations', value());
    else if (flag === '--seed') {
      const v = value();
      opts.seed = v === 'random' ? Date.now() % 4294967296 : whole('--seed', v) % 4294967296;
    } else if (flag === '--start') opts.start = whole('--start', value());
    else if (flag === '--show') opts.show = whole('--show', value());
    else if (flag === '--help' || flag === '-h') {
      console.log(USAGE);
      process.exit(0);
    } else throw new Error(`unknown argument ${argv[i]}`);
  }
  return opts;
}

const mib = (bytes) => `${(bytes / 1024 / 1024).toFixed(1)} MiB`;
const inspect = (v) => util.inspect(v, { depth: 6, maxArrayLength: 24, maxStringLength: 200, breakLength: 120 });

/** One case, in full: what was generated, what the decoder made of it, which properties failed. */
function show(seed, index) {
  const c = generateCase(seed, index);
  console.log(`seed ${seed}, iteration ${index}: ${c.target} ${c.type} (${c.wrapper ?? 'direct'}; ${c.mutations.join(', ') || 'unmutated'})`);
  console.log('input:', inspect(c.input));
  if (c.depth) console.log('depth:', inspect(c.depth));
  let result;
  try {
    result = c.target === 'base64' ? decodeBase64(c.input) : c.target === 'depth_payload' ? decodeDepthPayload(c.input, c.depth) : decodeHostMessage(c.input);
  } catch (e) {
    result = `threw ${e?.name}: ${e?.message}`;
  }
  console.log('result:', inspect(result));
  const { outcome, violations } = checkCase(generateCase(seed, index));
  console.log(`outcome: ${outcome}`);
  for (const v of violations) console.log(`VIOLATION: ${v}`);
  return violations.length === 0;
}

function printTable(title, rows) {
  console.log(title);
  const width = Math.max(...rows.map(([k]) => k.length));
  for (const [k, v] of rows) console.log(`  ${k.padEnd(width)}  ${v}`);
}

function main() {
  let opts;
  try {
    opts = parseArgs(process.argv.slice(2));
  } catch (e) {
    console.error(`fuzz-bridge: ${e.message}\n${USAGE}`);
    process.exit(2);
  }
  if (opts.show !== null) process.exit(show(opts.seed, opts.show) ? 0 : 1);

  console.log(`fuzzing web/ios-bridge.js decoders: seed ${opts.seed}, iterations ${opts.start}..${opts.start + opts.iterations - 1}`);
  const r = runFuzz({
    seed: opts.seed,
    iterations: opts.iterations,
    start: opts.start,
    onSample: (i, heap) => console.log(`  ${String(i).padStart(9)} cases, heapUsed ${mib(heap)}`),
  });
  const outcomes = Object.entries(r.outcomes).sort(([a], [b]) => a.localeCompare(b));
  const decoded = outcomes.filter(([k]) => k.startsWith('decoded:')).reduce((n, [, v]) => n + v, 0);
  const rejected = outcomes.filter(([k]) => k.startsWith('rejected:')).reduce((n, [, v]) => n + v, 0);
  console.log(`iterations: ${r.iterations}`);
  console.log(`messages: ${decoded} decoded, ${rejected} rejected`);
  printTable('outcomes:', outcomes.map(([k, v]) => [k, String(v)]));
  printTable(
    'per message type (cases: decoded / rejected):',
    Object.entries(r.byType)
      .sort(([a], [b]) => a.localeCompare(b))
      .map(([k, t]) => [k, `${t.cases}: ${t.decoded} / ${t.rejected}`]),
  );
  console.log(`elapsed: ${r.elapsed_s.toFixed(1)} s (${((r.elapsed_s / r.iterations) * 1e6).toFixed(1)} us per case)`);
  console.log(`peak heapUsed: ${mib(r.peakHeapUsed)}`);
  if (r.violations.length) {
    console.log(`\n${r.violations.length} case(s) broke a property${r.violations.length >= 10 ? ' (stopped at 10)' : ''}:`);
    for (const v of r.violations) {
      console.log(`  seed ${v.seed} iteration ${v.iteration}: ${v.type} (${v.wrapper ?? 'direct'}; ${v.mutations.join(', ') || 'unmutated'})`);
      for (const text of v.violations) console.log(`    ${text}`);
      console.log(`    reproduce: node scripts/fuzz-bridge.mjs --seed ${v.seed} --show ${v.iteration}`);
    }
    process.exit(1);
  }
  console.log('no property violated');
}

main();
