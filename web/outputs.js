// The engine's outputs as text: a log list (not live), a polite live region for utterances and an
// assertive one for warning/urgent utterances, and speech. Used by the player and the live
// screens alike; `speaker` is anything with `speak(emitted, { force })` (web/speech.js's
// Speaker, or the iOS host's synthesiser).

const MAX_LOG_ENTRIES = 400;
const MAX_KEPT_OUTPUTS = 5000;

export class OutputPanel {
  /**
   * @param {{ log: HTMLOListElement, polite: HTMLElement, assertive: HTMLElement, speaker: { speak(emitted: object, opts?: { force?: boolean }): void } }} els
   */
  constructor({ log, polite, assertive, speaker }) {
    this.log = log;
    this.polite = polite;
    this.assertive = assertive;
    this.speaker = speaker;
    this.outputs = [];
    /** The last utterance `{ t_s, output }` announced (for Repeat). */
    this.lastUtterance = null;
    this.utteranceCount = 0;
  }

  clear() {
    this.outputs = [];
    this.lastUtterance = null;
    this.utteranceCount = 0;
    this.log.replaceChildren();
    this.polite.replaceChildren();
    this.assertive.replaceChildren();
    this.polite.parentElement?.classList.remove('urgent');
  }

  /**
   * Add outputs `{ t_s, output }`. `live`: announce and speak them (normal playback); seeking
   * and replaying catch-up only log them.
   */
  add(emitted, { live }) {
    if (emitted.length === 0) return;
    const stickToBottom = this.log.scrollHeight - this.log.scrollTop - this.log.clientHeight < 24;
    const frag = document.createDocumentFragment();
    for (const e of emitted) {
      this.outputs.push(e);
      if (e.output?.type === 'utterance') {
        this.utteranceCount += 1;
        this.lastUtterance = e;
      }
      frag.append(logEntry(e));
    }
    if (this.outputs.length > MAX_KEPT_OUTPUTS) this.outputs.splice(0, this.outputs.length - MAX_KEPT_OUTPUTS);
    this.log.append(frag);
    while (this.log.childElementCount > MAX_LOG_ENTRIES) this.log.firstElementChild.remove();
    if (stickToBottom) this.log.scrollTop = this.log.scrollHeight;
    if (!live) {
      // Catch-up after a seek: show the latest utterance (one polite update), speak nothing.
      const last = emitted.findLast((e) => e.output?.type === 'utterance');
      if (last) this.announce(last.output);
      return;
    }
    // Speak each in order (the speaker keeps no backlog); put only the most important recent
    // one in the live regions, so a burst (fast playback) is one announcement, not many.
    const said = emitted.filter((e) => e.output?.type === 'utterance');
    for (const e of said) this.speaker.speak(e);
    const urgent = said.findLast((e) => isUrgent(e.output));
    const shown = urgent ?? said[said.length - 1];
    if (shown) this.announce(shown.output);
  }

  /**
   * A line from the host, not the engine (what the user said or typed), in the log only: it is
   * not an output, so it is not kept in `outputs` and never announced.
   */
  note(kind, text) {
    const li = document.createElement('li');
    li.className = 'note';
    const k = document.createElement('span');
    k.className = 'kind';
    k.textContent = kind;
    const body = document.createElement('span');
    body.textContent = text;
    li.append(k, ' ', body);
    this.log.append(li);
    while (this.log.childElementCount > MAX_LOG_ENTRIES) this.log.firstElementChild.remove();
    this.log.scrollTop = this.log.scrollHeight;
  }

  /** Say the last utterance again: announce it and speak it now (even while speech is paused). */
  repeat() {
    const e = this.lastUtterance;
    if (!e) return false;
    this.announce(e.output);
    this.speaker.speak(e, { force: true });
    return true;
  }

  announce(u) {
    const urgent = isUrgent(u);
    // Only one of the two regions holds text; a fresh node makes repeated text announce again.
    const span = document.createElement('span');
    span.textContent = u.text;
    span.lang = u.language;
    if (urgent) {
      this.polite.replaceChildren();
      this.assertive.replaceChildren(span);
    } else {
      this.assertive.replaceChildren();
      this.polite.replaceChildren(span);
    }
    this.polite.parentElement?.classList.toggle('urgent', urgent);
  }
}

function logEntry({ t_s, output }) {
  const li = document.createElement('li');
  const time = document.createElement('span');
  time.className = 't';
  time.textContent = `${Number(t_s).toFixed(1)} s`;
  const kind = document.createElement('span');
  kind.className = 'kind';
  const text = document.createElement('span');
  const type = output?.type ?? 'unknown';
  li.className = type;
  switch (type) {
    case 'utterance':
      kind.textContent = `say (${output.priority}${output.interrupt ? ', interrupt' : ''})`;
      text.textContent = `“${output.text}”`;
      text.lang = output.language;
      if (output.priority === 'warning' || output.priority === 'urgent') li.classList.add(output.priority);
      break;
    case 'warning':
      kind.textContent = 'warning';
      text.textContent = `${output.code}: ${output.message}${output.input ? ` (${output.input})` : ''}`;
      li.classList.add('warning');
      break;
    case 'tracking_changed':
      kind.textContent = 'tracking';
      text.textContent = `${human(output.from)} → ${human(output.to)}`;
      break;
    case 'stage_changed':
      kind.textContent = 'stage';
      text.textContent = `${human(output.from)} → ${human(output.to)}`;
      break;
    case 'llm_request':
      kind.textContent = 'ask LLM';
      text.textContent = `#${output.id} about entity ${output.entity_id}, ${output.views?.length ?? 0} views`;
      break;
    case 'llm_cancel':
      kind.textContent = 'cancel LLM';
      text.textContent = `#${output.id}`;
      break;
    case 'target_locked':
      kind.textContent = 'target locked';
      text.textContent = `${output.label} (${human(output.source)}${output.certain ? '' : ', less certain'})`;
      break;
    case 'target_released':
      kind.textContent = 'target released';
      text.textContent = human(output.reason);
      li.classList.add('warning');
      break;
    default: {
      kind.textContent = type;
      const { type: _t, ...rest } = output ?? {};
      text.textContent = JSON.stringify(rest);
    }
  }
  li.append(time, kind, text);
  return li;
}

function isUrgent(u) {
  return u.priority === 'warning' || u.priority === 'urgent';
}

/** `not_available` -> `not available`. */
export function human(id) {
  return id == null ? '–' : String(id).replaceAll('_', ' ');
}
