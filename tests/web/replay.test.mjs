// The replay device of web_static/js/input/replay.js.
import assert from "node:assert/strict";
import { test } from "node:test";

import { checkCommand, ReplayDevice } from "../../web_static/js/input/replay.js";

const cmd = (x, grip = 0) => ({ position: [x, 0, 0.2], quaternion: [1, 0, 0, 0], grip });
const DT = 0.1;

test("commands follow the simulation's clock from the first state on", async () => {
  const replay = new ReplayDevice();
  assert.equal(replay.active, false);
  assert.equal(replay.at(0), null);
  const done = replay.start([cmd(0.1), cmd(0.2), cmd(0.3), cmd(0.4)], DT);
  assert.deepEqual(replay.at(5.0), { command: cmd(0.1), fresh: true }); // t0 = 5 s
  assert.deepEqual(replay.at(5.04), { command: cmd(0.1), fresh: false }); // not due yet: held
  assert.deepEqual(replay.at(5.1), { command: cmd(0.2), fresh: true });
  assert.equal(replay.active, true);
  // A session that fell behind and caught up skips to the command due now.
  assert.deepEqual(replay.at(5.3), { command: cmd(0.4), fresh: true });
  assert.equal(replay.active, false);
  assert.equal(await done, 4);
});

test("stopping ends the replay with the commands played so far; a new start replaces the list", async () => {
  const replay = new ReplayDevice();
  const first = replay.start([cmd(0.1), cmd(0.2), cmd(0.3)], DT);
  replay.at(0);
  const second = replay.start([cmd(0.4), cmd(0.5)], DT);
  assert.equal(await first, 1);
  assert.deepEqual(replay.at(1).command, cmd(0.4));
  replay.stop();
  assert.equal(await second, 1);
  assert.equal(replay.at(2), null);
  assert.equal(await replay.start([], DT), 0);
});

test("a bad command or step is refused before anything plays, naming it", () => {
  const replay = new ReplayDevice();
  assert.throws(() => replay.start([cmd(0.1), { position: [0, 0], grip: 0 }], DT), /command 1: position/);
  assert.throws(() => replay.start([cmd(0.1)], 0), /dt must be > 0/);
  assert.equal(replay.active, false);
  assert.throws(() => checkCommand({ position: [0, 0, 0], quaternion: [1, 0, 0, NaN] }, 4), /command 4: quaternion/);
  assert.throws(() => checkCommand({ position: [0, 0, 0], grip: 2 }, 0), /grip/);
  assert.throws(() => checkCommand(null, 0), /position/);
});

test("the command file form of pancake play is accepted", () => {
  assert.deepEqual(checkCommand({ position: [0, 0, 0.1], quat: [0, 1, 0, 0], grip: 0.5 }, 0), {
    position: [0, 0, 0.1],
    quaternion: [0, 1, 0, 0],
    grip: 0.5,
  });
  assert.deepEqual(checkCommand({ position: [0, 0, 0.1] }, 0), { position: [0, 0, 0.1], quaternion: [1, 0, 0, 0], grip: 0 });
});
