// The hand target every input device steers: one pose and grip, moved by twists (keyboard, gamepad),
// increments (mouse drags) or set outright (WebXR), always clamped into the workspace.

import { applyIncrement, clampToWorkspace, integrateTwist, quatNormalize } from "../pose.js";

/** Longest step integrated at once (s): a tab that was in the background must not jump the hand. */
export const MAX_STEP = 0.1;

export class HandTarget {
  /** `workspace` is {lo: [3], hi: [3]} in m (world frame). */
  constructor(workspace) {
    this.workspace = workspace;
    this.position = null;
    this.quaternion = null;
    this.clamped = false;
  }

  /** Whether the target has been placed (it starts at the hand's pose in the first state). */
  get ready() {
    return this.position !== null;
  }

  /** Put the target at `pose` ({position, quaternion}), e.g. where the hand is after a reset. */
  reset(pose) {
    const { position, clamped } = clampToWorkspace(pose.position, this.workspace.lo, this.workspace.hi);
    this.position = position;
    this.quaternion = quatNormalize(pose.quaternion);
    this.clamped = clamped;
  }

  /** The current pose {position, quaternion}. */
  get pose() {
    return { position: this.position, quaternion: this.quaternion };
  }

  /** Move at the world-frame `twist` for `dt` s (capped at MAX_STEP). */
  advance(twist, dt) {
    if (!this.ready) return;
    this._take(integrateTwist(this.pose, twist, Math.min(Math.max(dt, 0), MAX_STEP), this.workspace));
  }

  /** Move by a world-frame translation `dp` (m) and rotation vector `dr` (rad). */
  nudge(dp, dr) {
    if (!this.ready) return;
    this._take(applyIncrement(this.pose, dp, dr, this.workspace));
  }

  /** Go to `pose` outright (a tracked device's absolute target), clamped. */
  place(pose) {
    this._take(applyIncrement(pose, [0, 0, 0], [0, 0, 0], this.workspace));
  }

  _take(next) {
    this.position = next.position;
    this.quaternion = next.quaternion;
    this.clamped = next.clamped;
  }
}
