// The browser's input devices wired to the pure mappings: keyboard and mouse listeners, and the
// Gamepad API polled every animation frame. Each device keeps its latest value; the page's 60 Hz pose
// loop reads them all (latest-value slots: a slow or bursty device never queues poses).

import { dragIncrement, wheelIncrement } from "./mouse.js";
import { gamepadInput } from "./gamepad.js";
import { isBound, keyboardGrip, keyboardTwist, nextGripLatch } from "./keyboard.js";

/** Keys held, the grip latch and the keyboard's twist. Keys typed into form fields are left alone;
 * losing focus releases every key (a key released outside the page never sends keyup). */
export class KeyboardDevice {
  constructor(target = window) {
    this.held = new Set();
    this.latched = false;
    target.addEventListener("keydown", (e) => this._down(e));
    target.addEventListener("keyup", (e) => this.held.delete(e.code));
    target.addEventListener("blur", () => this.held.clear());
  }

  _down(e) {
    if (e.target?.closest?.("input, select, textarea") || e.ctrlKey || e.metaKey) return;
    if (!isBound(e.code)) return;
    e.preventDefault(); // Space would scroll, arrows would move the page
    if (!e.repeat) this.latched = nextGripLatch(this.latched, e.code);
    this.held.add(e.code);
  }

  get twist() {
    return keyboardTwist(this.held);
  }

  get grip() {
    return keyboardGrip(this.held, this.latched);
  }
}

/** Drags and wheel turns on the control pad element, gathered as world-frame increments until taken. */
export class MouseDevice {
  constructor(pad) {
    this.dp = [0, 0, 0];
    this.dr = [0, 0, 0];
    this._last = null;
    pad.addEventListener("contextmenu", (e) => e.preventDefault()); // right drag rotates
    pad.addEventListener("pointerdown", (e) => {
      pad.setPointerCapture(e.pointerId);
      this._last = [e.clientX, e.clientY];
      e.preventDefault();
    });
    pad.addEventListener("pointermove", (e) => {
      if (this._last === null || e.buttons === 0) return;
      const [x, y] = this._last;
      this._last = [e.clientX, e.clientY];
      this._add(dragIncrement(e.clientX - x, e.clientY - y, e));
    });
    const end = () => (this._last = null);
    pad.addEventListener("pointerup", end);
    pad.addEventListener("pointercancel", end);
    pad.addEventListener(
      "wheel",
      (e) => {
        e.preventDefault();
        this._add(wheelIncrement(e.deltaY, e.deltaMode));
      },
      { passive: false },
    );
  }

  _add({ dp, dr }) {
    for (let i = 0; i < 3; i++) {
      this.dp[i] += dp[i];
      this.dr[i] += dr[i];
    }
  }

  /** The increments gathered since the last call, {dp, dr}; resets them. */
  take() {
    const out = { dp: this.dp, dr: this.dr };
    this.dp = [0, 0, 0];
    this.dr = [0, 0, 0];
    return out;
  }
}

/** The first connected gamepad's latest input, polled every animation frame. */
export class GamepadDevice {
  constructor(onChange = () => {}) {
    this.input = null;
    this.id = null;
    this._onChange = onChange;
    const poll = () => {
      this.poll();
      requestAnimationFrame(poll);
    };
    requestAnimationFrame(poll);
  }

  poll() {
    const pads = navigator.getGamepads?.() ?? [];
    const pad = [...pads].find((p) => p && p.connected);
    const id = pad ? pad.id : null;
    if (id !== this.id) {
      this.id = id;
      this._onChange(id);
    }
    this.input = pad ? gamepadInput(pad) : null;
  }

  get twist() {
    return this.input ?? { linear: [0, 0, 0], angular: [0, 0, 0] };
  }

  get grip() {
    return this.input?.grip ?? 0;
  }
}
