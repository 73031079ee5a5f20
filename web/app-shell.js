// The screen router: one page, four screens (`#guide`, `#tutorial`, `#settings`, `#player`),
// chosen by the URL hash so links, bookmarks and the browser's back button work.
//
// Each screen is a `<section class="screen" id="NAME">` with an `<h2 tabindex="-1">`; only the
// current one is shown. Elements with `data-screens="guide tutorial"` are shown with any of the
// screens they name (the live panel shared by the guide and the tutorial). The `<nav>` links
// carry `aria-current="page"` on the current screen. When the screen changes, focus moves to its
// heading, so a screen-reader user hears where they are (not on the first load: the page must
// not steal focus before the user has done anything).
//
// In-page links to things that are not screens (the skip link) move focus to their target
// without touching the hash, so they do not fill the history or change screens.

export const SCREENS = Object.freeze(['guide', 'tutorial', 'settings', 'player']);

const TITLES = { guide: 'Guide', tutorial: 'Tutorial', settings: 'Settings', player: 'Session player' };

export class Router {
  /**
   * @param {{ doc?: Document, win?: Window, onChange?: (from: string|null, to: string) => void }} opts
   *   `onChange` runs after the new screen is shown (the old one is already hidden).
   */
  constructor({ doc = document, win = window, onChange = () => {} } = {}) {
    this.doc = doc;
    this.win = win;
    this.onChange = onChange;
    this.current = null;
    this.defaultScreen = 'player';
    this.baseTitle = doc.title.split(':')[0].trim() || 'Touvigation';
  }

  /**
   * Show the screen named by the hash, or `defaultScreen` (recorded in the URL with
   * `replaceState`, so Back leaves the app rather than bouncing to an empty hash).
   */
  start(defaultScreen) {
    this.defaultScreen = SCREENS.includes(defaultScreen) ? defaultScreen : 'player';
    this.win.addEventListener('hashchange', () => this.show(this.fromHash(), { focus: true }));
    this.doc.addEventListener('click', (e) => this.onLinkClick(e));
    const first = this.fromHash();
    if (first !== this.hashName()) {
      const url = new URL(this.win.location.href);
      url.hash = first;
      this.win.history.replaceState(this.win.history.state, '', url);
    }
    this.show(first, { focus: false });
  }

  /** Go to a screen (a history entry, like following a link). */
  go(name) {
    if (!SCREENS.includes(name)) return;
    if (this.hashName() === name) this.show(name, { focus: true });
    else this.win.location.hash = name;
  }

  hashName() {
    return decodeURIComponent(this.win.location.hash.replace(/^#/, ''));
  }

  /** The screen for the current hash: a screen name, the screen holding that id, or the default. */
  fromHash() {
    const name = this.hashName();
    if (SCREENS.includes(name)) return name;
    const el = name ? this.doc.getElementById(name) : null;
    const screen = el?.closest('.screen');
    return screen && SCREENS.includes(screen.id) ? screen.id : this.defaultScreen;
  }

  show(name, { focus }) {
    const from = this.current;
    if (from === name) return;
    for (const s of SCREENS) {
      const section = this.doc.getElementById(s);
      if (section) section.hidden = s !== name;
    }
    for (const el of this.doc.querySelectorAll('[data-screens]')) {
      el.hidden = !el.dataset.screens.split(/\s+/).includes(name);
    }
    for (const a of this.doc.querySelectorAll('nav[aria-label="Screens"] a[href^="#"]')) {
      if (a.getAttribute('href') === `#${name}`) a.setAttribute('aria-current', 'page');
      else a.removeAttribute('aria-current');
    }
    this.doc.title = `${TITLES[name]}: ${this.baseTitle}`;
    const skip = this.doc.querySelector('.skip-link');
    const target = this.doc.getElementById(name)?.dataset.skipTo;
    if (skip && target) skip.setAttribute('href', `#${target}`);
    this.current = name;
    if (focus) this.doc.getElementById(`${name}-heading`)?.focus();
    this.onChange(from, name);
  }

  onLinkClick(e) {
    if (e.defaultPrevented || e.button !== 0 || e.metaKey || e.ctrlKey || e.shiftKey || e.altKey) return;
    const a = e.target instanceof Element ? e.target.closest('a[href^="#"]') : null;
    if (!a) return;
    const id = decodeURIComponent(a.getAttribute('href').slice(1));
    if (SCREENS.includes(id) || !id) return; // screen links change the hash as links do
    const el = this.doc.getElementById(id);
    if (!el) return;
    e.preventDefault();
    const screen = el.closest('.screen');
    if (screen && screen.id !== this.current) this.go(screen.id);
    if (!el.hasAttribute('tabindex') && !el.matches('a[href], button, input, select, textarea')) el.setAttribute('tabindex', '-1');
    el.focus();
  }
}

/**
 * Which screen to open when the URL names none: the live guide where there are live sensors
 * (inside the iOS host, or where WebXR immersive AR is supported), else the player, which plays
 * the embedded default session so a newcomer at a desktop hears guidance without a phone.
 */
export async function defaultScreen(win = window) {
  if (win.webkit?.messageHandlers?.touvigation) return 'guide';
  if (await immersiveArSupported(win)) return 'guide';
  return 'player';
}

/**
 * Whether WebXR `immersive-ar` is supported. The browser's own answer decides first, so a
 * desktop without WebXR never loads web/webxr.js; where it says yes, webxr.js's
 * `webxrSupport` (which also checks the features the app needs) has the last word.
 */
export async function immersiveArSupported(win = window) {
  const xr = win.navigator?.xr;
  if (!xr?.isSessionSupported) return false;
  let supported = false;
  try {
    supported = await xr.isSessionSupported('immersive-ar');
  } catch {
    return false;
  }
  if (!supported) return false;
  try {
    const { webxrSupport } = await import('./webxr.js');
    if (typeof webxrSupport !== 'function') return true;
    return (await webxrSupport(win.navigator)).immersiveAr === true;
  } catch {
    return true; // the browser says yes; the guide screen reports any problem when started
  }
}
