// The XR controllers: poses (three.js keeps the grip and target-ray spaces in the room frame)
// and button edges from each controller's xr-standard gamepad.
import * as THREE from 'three';

// xr-standard gamepad indices (Meta Touch): trigger, squeeze, -, thumbstick, A/X, B/Y.
export const BUTTONS = { trigger: 0, squeeze: 1, thumbstick: 3, primary: 4, secondary: 5 };

export class Controllers {
  constructor(renderer, scene) {
    this.hands = {}; // handedness -> {ray, grip, source, pressed: {name: bool}}
    for (const i of [0, 1]) {
      const ray = renderer.xr.getController(i);
      const grip = renderer.xr.getControllerGrip(i);
      scene.add(ray, grip);
      const line = new THREE.Line(
        new THREE.BufferGeometry().setFromPoints([new THREE.Vector3(0, 0, 0), new THREE.Vector3(0, 0, -0.6)]),
        new THREE.LineBasicMaterial({ color: 0xffffff }));
      ray.add(line);
      const body = new THREE.Mesh(new THREE.BoxGeometry(0.03, 0.03, 0.09),
        new THREE.MeshStandardMaterial({ color: 0x333333 }));
      grip.add(body);
      const entry = { ray, grip, source: null, pressed: {} };
      ray.addEventListener('connected', (ev) => {
        entry.source = ev.data;
        this.hands[ev.data.handedness] = entry;
      });
      ray.addEventListener('disconnected', () => {
        for (const [k, v] of Object.entries(this.hands)) if (v === entry) delete this.hands[k];
        entry.source = null;
      });
    }
  }

  // Calls onEdge(hand, button, down) for each change since the last call.
  poll(onEdge) {
    for (const [hand, e] of Object.entries(this.hands)) {
      const pad = e.source && e.source.gamepad;
      if (!pad) continue;
      for (const [name, idx] of Object.entries(BUTTONS)) {
        const b = pad.buttons[idx];
        const down = !!b && (b.pressed || b.value > 0.5);
        if (down !== !!e.pressed[name]) {
          e.pressed[name] = down;
          onEdge(hand, name, down);
        }
      }
    }
  }

  isDown(hand, name) {
    return !!(this.hands[hand] && this.hands[hand].pressed[name]);
  }

  gripMatrix(hand) {
    const e = this.hands[hand];
    return e ? e.grip.matrixWorld : null;
  }
}
