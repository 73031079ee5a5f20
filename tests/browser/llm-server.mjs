// A scripted stand-in for an OpenAI-compatible chat-completions server (node:http, port 0), for
// tests/browser/llm-client.test.mjs.
//
// Every request is recorded ({ method, path, headers, body (parsed JSON or null), raw, aborted,
// answeredWith }); each answer is taken from the script queue (`server.script([...])`), or
// `valid` when it is empty. Steps:
//   valid           200, content = JSON text matching the object schema (VALID_CONTENT)
//   malformed       200, content = broken JSON (MALFORMED_CONTENT), passed on verbatim
//   fenced          200, content = VALID_CONTENT inside a ```json fence
//   refusal         200, message.refusal set, content null
//   content_filter  200, finish_reason "content_filter"
//   non_chat        200, a JSON body that is not a chat completion
//   html            200, an HTML page
//   long            200, content longer than the engine's 64 KiB limit
//   500 / 401 / 429 / 400  that status with an OpenAI-style error body (401 echoes the key it got)
//   hang            never answers (until the client gives up); `aborted` becomes true
//   slow            answers `valid` after SLOW_MS
//   close           destroys the connection without answering

import http from 'node:http';

export const VALID_OBJECT = {
  label: 'mug',
  confidence: 0.9,
  material: 'ceramic',
  shape: 'cylinder with a handle',
  texture: 'smooth glaze',
  size: 'about 10 cm tall',
  tactile_features: ['handle on the right', 'rim'],
  sits_on: 'table',
  nearby_objects: ['laptop'],
};
export const VALID_CONTENT = JSON.stringify(VALID_OBJECT);
export const MALFORMED_CONTENT = '{"label": "mug", "confidence": 0.9,';
export const SLOW_MS = 120;

function completion(message, finish_reason = 'stop') {
  return {
    id: 'chatcmpl-test',
    object: 'chat.completion',
    created: 0,
    model: 'test-model',
    choices: [{ index: 0, message: { role: 'assistant', ...message }, finish_reason }],
    usage: { prompt_tokens: 1, completion_tokens: 1, total_tokens: 2 },
  };
}

function sendJson(res, status, obj) {
  const body = JSON.stringify(obj);
  res.writeHead(status, { 'Content-Type': 'application/json', 'Content-Length': Buffer.byteLength(body) });
  res.end(body);
}

function errorBody(message, type, code) {
  return { error: { message, type, param: null, code } };
}

export async function startLlmServer() {
  const requests = [];
  let queue = [];
  let active = 0;
  let maxActive = 0;
  const abortWaiters = [];

  const answer = (step, req, res, record) => {
    switch (step) {
      case 'valid':
        return sendJson(res, 200, completion({ content: VALID_CONTENT }));
      case 'malformed':
        return sendJson(res, 200, completion({ content: MALFORMED_CONTENT }));
      case 'fenced':
        return sendJson(res, 200, completion({ content: `\`\`\`json\n${VALID_CONTENT}\n\`\`\`\n` }));
      case 'refusal':
        return sendJson(res, 200, completion({ content: null, refusal: "I'm sorry, I can't help with that." }));
      case 'content_filter':
        return sendJson(res, 200, completion({ content: '' }, 'content_filter'));
      case 'non_chat':
        return sendJson(res, 200, { object: 'list', data: [{ id: 'test-model', object: 'model' }] });
      case 'html':
        res.writeHead(200, { 'Content-Type': 'text/html' });
        return res.end('<!doctype html><title>Router login</title><p>Please log in.</p>');
      case 'long':
        return sendJson(res, 200, completion({ content: JSON.stringify({ ...VALID_OBJECT, texture: 'x'.repeat(70 * 1024) }) }));
      case '500':
        return sendJson(res, 500, errorBody('The server had an error while processing your request.', 'server_error', null));
      case '429':
        return sendJson(res, 429, errorBody('Rate limit reached. Please try again.', 'requests', 'rate_limit_exceeded'));
      case '400':
        return sendJson(res, 400, errorBody('Invalid schema for response_format.', 'invalid_request_error', 'invalid_request'));
      case '401': {
        const got = String(req.headers.authorization ?? '').replace(/^Bearer /, '');
        return sendJson(res, 401, errorBody(`Incorrect API key provided: ${got}. You can find your API key at https://example.invalid/keys.`, 'invalid_request_error', 'invalid_api_key'));
      }
      case 'hang':
        return; // the client's timeout or cancel ends it
      case 'slow': {
        const timer = setTimeout(() => answer('valid', req, res, record), SLOW_MS);
        res.on('close', () => clearTimeout(timer));
        return;
      }
      case 'close':
        return req.socket.destroy();
      default:
        return sendJson(res, 500, errorBody(`unknown script step ${step}`, 'test', null));
    }
  };

  const server = http.createServer((req, res) => {
    active += 1;
    maxActive = Math.max(maxActive, active);
    const chunks = [];
    req.on('data', (c) => chunks.push(c));
    req.on('end', () => {
      const raw = Buffer.concat(chunks).toString('utf8');
      let body = null;
      try {
        body = JSON.parse(raw);
      } catch {
        body = null;
      }
      const step = queue.length ? queue.shift() : 'valid';
      const record = { method: req.method, path: req.url, headers: { ...req.headers }, body, raw, aborted: false, answeredWith: step };
      requests.push(record);
      res.on('close', () => {
        active -= 1;
        if (!res.writableFinished) {
          record.aborted = true;
          for (const w of abortWaiters.splice(0)) w();
        }
      });
      answer(step, req, res, record);
    });
  });
  await new Promise((resolve) => server.listen(0, '127.0.0.1', resolve));
  const { port } = server.address();

  return {
    url: `http://127.0.0.1:${port}`,
    requests,
    /** Set the answers for the next requests, in order. */
    script(steps) {
      queue = [...steps];
    },
    /** Forget recorded requests and the script. */
    reset() {
      requests.length = 0;
      queue = [];
      maxActive = active;
    },
    get active() {
      return active;
    },
    get maxActive() {
      return maxActive;
    },
    /** Resolves when a request the server had not answered was aborted by the client. */
    nextAbort() {
      return new Promise((resolve) => abortWaiters.push(resolve));
    },
    async close() {
      server.closeAllConnections();
      await new Promise((resolve) => server.close(resolve));
    },
  };
}
