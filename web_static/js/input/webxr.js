// WebXR controllers and hand tracking as an input device (where the browser supports them).
//
// WebXR runs only in a secure context: HTTPS, or http://localhost / 127.0.0.1. An immersive session
// needs a WebGL layer to receive frames; this one only clears it (transparent in passthrough AR): the
// kitchen is watched in the page's viewer. Controllers: hold the squeeze button to move the hand
// (clutch), the trigger grips. Tracked hands: the hand moves while tracked, a thumb-index pinch grips.

import {
  clutchTarget,
  engageClutch,
  pinchGrip,
  pointDistance,
  xrTransformToWorld,
} from "./xr.js";

const TRIGGER = 0; // xr-standard gamepad mapping
const SQUEEZE = 1;

/** The immersive mode this browser can start ("immersive-ar" preferred for passthrough), or null. */
export async function xrMode() {
  if (!window.isSecureContext || !navigator.xr) return null;
  for (const mode of ["immersive-ar", "immersive-vr"]) {
    try {
      if (await navigator.xr.isSessionSupported(mode)) return mode;
    } catch {
      // a browser that knows WebXR but not this mode
    }
  }
  return null;
}

export class XRDevice {
  /** `handTarget()` returns the current hand target {position, quaternion}, anchored on clutching;
   * `onEnd()` is called when the immersive session ends. */
  constructor(handTarget, onEnd = () => {}) {
    this.handTarget = handTarget;
    this.onEnd = onEnd;
    this.session = null;
    this.target = null; // absolute target while clutched, else null
    this.grip = 0;
    this.source = null; // "controller" or "hand"
    this._anchor = null;
  }

  get active() {
    return this.session !== null;
  }

  async start(mode) {
    const session = await navigator.xr.requestSession(mode, {
      optionalFeatures: ["local-floor", "hand-tracking"],
    });
    const canvas = document.createElement("canvas");
    const gl = canvas.getContext("webgl", { xrCompatible: true, alpha: true });
    await gl.makeXRCompatible?.();
    session.updateRenderState({ baseLayer: new XRWebGLLayer(session, gl) });
    let space;
    try {
      space = await session.requestReferenceSpace("local-floor");
    } catch {
      space = await session.requestReferenceSpace("local");
    }
    this.session = session;
    session.addEventListener("end", () => {
      this.session = null;
      this.target = null;
      this._anchor = null;
      this.grip = 0;
      this.onEnd();
    });
    const onFrame = (time, frame) => {
      session.requestAnimationFrame(onFrame);
      const layer = session.renderState.baseLayer;
      gl.bindFramebuffer(gl.FRAMEBUFFER, layer.framebuffer);
      gl.clearColor(0, 0, 0, 0);
      gl.clear(gl.COLOR_BUFFER_BIT);
      this._read(frame, space);
    };
    session.requestAnimationFrame(onFrame);
  }

  stop() {
    this.session?.end();
  }

  _pick(sources) {
    const list = [...sources];
    return list.find((s) => s.handedness === "right") ?? list[0] ?? null;
  }

  _read(frame, space) {
    const source = this._pick(frame.session.inputSources);
    if (!source) {
      this.grip = 0;
      this._release();
      return;
    }
    if (source.hand) {
      const wrist = frame.getJointPose(source.hand.get("wrist"), space);
      const thumb = frame.getJointPose(source.hand.get("thumb-tip"), space);
      const index = frame.getJointPose(source.hand.get("index-finger-tip"), space);
      if (!wrist) {
        this._release();
        return;
      }
      this.source = "hand";
      this.grip = thumb && index ? pinchGrip(pointDistance(thumb.transform.position, index.transform.position)) : 0;
      this._follow(xrTransformToWorld(wrist.transform), true);
      return;
    }
    const pose = source.gripSpace ? frame.getPose(source.gripSpace, space) : null;
    const buttons = source.gamepad?.buttons ?? [];
    if (!pose) {
      this._release();
      return;
    }
    this.source = "controller";
    this.grip = buttons[TRIGGER]?.value ?? 0;
    this._follow(xrTransformToWorld(pose.transform), Boolean(buttons[SQUEEZE]?.pressed));
  }

  _follow(devicePose, engaged) {
    if (!engaged) {
      this._release();
      return;
    }
    if (this._anchor === null) this._anchor = engageClutch(devicePose, this.handTarget());
    this.target = clutchTarget(this._anchor, devicePose);
  }

  _release() {
    this._anchor = null;
    this.target = null;
  }
}
