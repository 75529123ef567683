// A replayed command list as an input device (a command file of `pancake play`, or a scripted player's
// commands, played through the page's own connection).
//
// The replay follows the simulation's clock, not the page's: command k is the target from simulated
// time t0 + k dt on, where t0 is the time of the first state after the start. A session that runs
// slower than real time (a busy server) so still gets every command at its moment, as recorded.

/** A command as the page plays it: {position: [3] m, quaternion: [4] wxyz, grip: [0, 1]}. Accepts the
 * command file form of `pancake play` too (`quat` for the quaternion; quaternion and grip optional,
 * identity and 0 by default). Throws a RangeError naming the command and field that is wrong. */
export function checkCommand(command, index) {
  const bad = (field) => new RangeError(`command ${index}: ${field} is missing or not finite numbers`);
  const finite = (v, n) => Array.isArray(v) && v.length === n && v.every(Number.isFinite);
  if (!finite(command?.position, 3)) throw bad("position (3 numbers, m)");
  const quaternion = command.quaternion ?? command.quat ?? [1, 0, 0, 0];
  if (!finite(quaternion, 4)) throw bad("quaternion (4 numbers, wxyz)");
  const grip = command.grip ?? 0;
  if (!Number.isFinite(grip) || grip < 0 || grip > 1) throw bad("grip (0..1)");
  return { position: [...command.position], quaternion: [...quaternion], grip };
}

export class ReplayDevice {
  constructor() {
    this.commands = [];
    this.dt = 1 / 60;
    this.t0 = null;
    this.index = -1; // the command last taken
    this._done = null;
  }

  /** Whether commands are left to play. */
  get active() {
    return this._done !== null;
  }

  /** Play `commands`, one every `dt` s of simulated time (every command is checked before any plays);
   * resolves with the number of commands played once the last is taken, or when stopped. */
  start(commands, dt = 1 / 60) {
    if (!(dt > 0)) throw new RangeError(`dt must be > 0 s, got ${dt}`);
    const checked = commands.map(checkCommand);
    this.stop();
    this.commands = checked;
    this.dt = dt;
    this.t0 = null;
    this.index = -1;
    const done = new Promise((resolve) => (this._done = resolve));
    if (!checked.length) this._finish();
    return done;
  }

  /** The command for simulated time `t` (s): {command, fresh} where fresh says it is a command not
   * taken before; null when not playing. Taking the last command ends the replay. */
  at(t) {
    if (!this.active) return null;
    if (this.t0 === null) this.t0 = t;
    const due = Math.min(this.commands.length - 1, Math.max(0, Math.round((t - this.t0) / this.dt)));
    const fresh = due > this.index;
    if (fresh) this.index = due;
    const command = this.commands[this.index];
    if (this.index === this.commands.length - 1) this._finish();
    return { command, fresh };
  }

  /** Stop playing; the remaining commands are dropped. */
  stop() {
    this._finish();
  }

  _finish() {
    const done = this._done;
    this._done = null;
    done?.(this.index + 1);
  }
}
