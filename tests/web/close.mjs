// Shared assertion of the JavaScript unit tests: two arrays of numbers equal within a tolerance.
import assert from "node:assert/strict";

/** Assert that `actual` and `expected` have the same length and differ by at most `tol` everywhere
 * (so -0 and 0 are the same, as they are on the wire). */
export function close(actual, expected, tol = 1e-9) {
  assert.equal(actual.length, expected.length, `[${actual}] and [${expected}] differ in length`);
  actual.forEach((v, i) => assert.ok(Math.abs(v - expected[i]) <= tol, `[${actual}] != [${expected}]`));
}
