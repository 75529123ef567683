// Pose math shared by every input device: quaternions (w, x, y, z), rotations, workspace clamping.
//
// Units and frames as on the wire (server/protocol.py): metres, seconds, radians; world frame z up with
// its origin at the centre of the griddle's top; quaternions are unit wxyz arrays of 4 numbers,
// positions and vectors arrays of 3. Every function is pure: it returns new arrays.

/** The identity rotation (wxyz). */
export const IDENTITY = Object.freeze([1, 0, 0, 0]);

/** Hamilton product a * b (wxyz): the rotation b followed by a. */
export function quatMultiply(a, b) {
  const [aw, ax, ay, az] = a;
  const [bw, bx, by, bz] = b;
  return [
    aw * bw - ax * bx - ay * by - az * bz,
    aw * bx + ax * bw + ay * bz - az * by,
    aw * by - ax * bz + ay * bw + az * bx,
    aw * bz + ax * by - ay * bx + az * bw,
  ];
}

/** The inverse rotation of a unit quaternion. */
export function quatConjugate(q) {
  return [q[0], -q[1], -q[2], -q[3]];
}

/** q scaled to unit length, with w >= 0 (q and -q are the same rotation; one sign keeps the stream
 * continuous). Throws on a zero or non-finite quaternion: it has no direction to keep. */
export function quatNormalize(q) {
  const n = Math.hypot(q[0], q[1], q[2], q[3]);
  if (!Number.isFinite(n) || n < 1e-12) {
    throw new RangeError(`cannot normalise quaternion [${q.join(", ")}]: zero or non-finite length`);
  }
  const s = q[0] < 0 ? -1 / n : 1 / n;
  return [q[0] * s, q[1] * s, q[2] * s, q[3] * s];
}

/** Rotation by `angle` rad about `axis` (any non-zero length; normalised here). */
export function quatFromAxisAngle(axis, angle) {
  const n = Math.hypot(axis[0], axis[1], axis[2]);
  if (!(n > 1e-12)) {
    throw new RangeError(`rotation axis [${axis.join(", ")}] has zero length`);
  }
  const s = Math.sin(angle / 2) / n;
  return [Math.cos(angle / 2), axis[0] * s, axis[1] * s, axis[2] * s];
}

/** Rotation by a rotation vector (axis times angle, rad); the zero vector is the identity. */
export function quatFromRotationVector(v) {
  const angle = Math.hypot(v[0], v[1], v[2]);
  return angle < 1e-12 ? [...IDENTITY] : quatFromAxisAngle(v, angle);
}

/** The rotation angle (rad, in [0, pi]) of a unit quaternion. */
export function quatAngle(q) {
  return 2 * Math.acos(Math.min(1, Math.abs(q[0])));
}

/** v (3,) rotated by the unit quaternion q. */
export function rotateVector(q, v) {
  const r = quatMultiply(quatMultiply(q, [0, v[0], v[1], v[2]]), quatConjugate(q));
  return [r[1], r[2], r[3]];
}

/** Position p clamped into the box [lo, hi] (m). Returns {position, clamped}: clamped is true when any
 * coordinate had to move. */
export function clampToWorkspace(p, lo, hi) {
  const position = p.map((v, i) => Math.min(hi[i], Math.max(lo[i], v)));
  return { position, clamped: position.some((v, i) => v !== p[i]) };
}

/** The pose moved by a world-frame translation `dp` (m) and a world-frame rotation vector `dr` (rad,
 * about the hand's own position), then clamped into the workspace {lo, hi}.
 * `pose` is {position: [3], quaternion: [4]}; returns {position, quaternion, clamped}. */
export function applyIncrement(pose, dp, dr, workspace) {
  const moved = pose.position.map((v, i) => v + dp[i]);
  const quaternion = quatNormalize(quatMultiply(quatFromRotationVector(dr), pose.quaternion));
  const { position, clamped } = clampToWorkspace(moved, workspace.lo, workspace.hi);
  return { position, quaternion, clamped };
}

/** The pose after moving for `dt` s at a world-frame twist {linear: m/s [3], angular: rad/s [3]}. */
export function integrateTwist(pose, twist, dt, workspace) {
  const dp = twist.linear.map((v) => v * dt);
  const dr = twist.angular.map((w) => w * dt);
  return applyIncrement(pose, dp, dr, workspace);
}

/** The sum of several twists (devices used at once add up). */
export function addTwists(...twists) {
  const linear = [0, 0, 0];
  const angular = [0, 0, 0];
  for (const t of twists) {
    for (let i = 0; i < 3; i++) {
      linear[i] += t.linear[i];
      angular[i] += t.angular[i];
    }
  }
  return { linear, angular };
}

/** The zero twist. */
export function zeroTwist() {
  return { linear: [0, 0, 0], angular: [0, 0, 0] };
}
