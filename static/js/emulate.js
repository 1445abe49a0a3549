// Test and desktop helper: an emulated Meta Quest 3 (npm `iwer`) and small functions that
// drive its controllers. Loaded only with ?emulate=quest3.
import * as THREE from 'three';
import { XRDevice, metaQuest3 } from 'iwer';

export async function installEmulator(stereo = false) {
  const device = new XRDevice(metaQuest3, { stereoEnabled: stereo });
  device.installRuntime({ forceInstall: true });
  return device;
}

// Pose of the emulated controller `hand` ('left' | 'right') in the room (local-floor) frame:
// position [x, y, z] metres, quaternion [x, y, z, w] (three.js / IWER order).
export function setControllerPose(device, hand, position, quaternionXYZW) {
  const c = device.controllers[hand];
  c.position.set(...position);
  if (quaternionXYZW) c.quaternion.set(...quaternionXYZW);
}

export function setButton(device, hand, id, value) {
  device.controllers[hand].updateButtonValue(id, value);
}

// Turn the emulated controller `hand` so that its target ray (the three.js ray Object3D `ray`)
// points at `target` (room frame, [x, y, z]).
export function aimRay(device, ray, hand, target) {
  const c = device.controllers[hand];
  ray.updateMatrixWorld(true);
  const origin = new THREE.Vector3().setFromMatrixPosition(ray.matrixWorld);
  const qRay = new THREE.Quaternion().setFromRotationMatrix(ray.matrixWorld);
  const look = new THREE.Matrix4().lookAt(origin, new THREE.Vector3(...target), new THREE.Vector3(0, 1, 0));
  const qWant = new THREE.Quaternion().setFromRotationMatrix(look);
  const qc = new THREE.Quaternion(c.quaternion.x, c.quaternion.y, c.quaternion.z, c.quaternion.w);
  const q = qWant.multiply(qRay.invert()).multiply(qc).normalize();
  c.quaternion.set(q.x, q.y, q.z, q.w);
}

// Put the emulated headset at `eye` looking at `target` (room frame, [x, y, z]).
export function lookFrom(device, eye, target) {
  const m = new THREE.Matrix4().lookAt(new THREE.Vector3(...eye), new THREE.Vector3(...target), new THREE.Vector3(0, 1, 0));
  const q = new THREE.Quaternion().setFromRotationMatrix(m);
  device.position.set(...eye);
  device.quaternion.set(q.x, q.y, q.z, q.w);
}
