// The small in-XR panel: a canvas texture on a plane in the room with the session buttons and
// the status line. The left controller's ray points at a button; its trigger presses it.
import * as THREE from 'three';

export const PANEL_BUTTONS = [
  ['take_control', 'Take control'], ['initialize', 'Initialize'], ['search', 'Search'],
  ['execute', 'Execute'], ['back', 'Back'], ['move', 'Move'],
  ['simulate_all', 'Simulate all'], ['record_waypoint', 'Record'], ['save', 'Save demo'],
  ['next_object', 'Next object'], ['follow', 'Follow mode'], ['gripper', 'Gripper'],
  ['recentre', 'Recentre'], ['clear_waypoints', 'Clear'], ['live', 'Live arm'],
  ['stop', 'STOP'],
];
const COLS = 3;
const W = 512;
const H = 448;
const HEAD = 64;
const CELL_H = (H - HEAD) / Math.ceil(PANEL_BUTTONS.length / COLS);

export class Panel {
  constructor(parent, widthM = 0.42) {
    this.canvas = document.createElement('canvas');
    this.canvas.width = W;
    this.canvas.height = H;
    this.ctx = this.canvas.getContext('2d');
    this.texture = new THREE.CanvasTexture(this.canvas);
    this.texture.colorSpace = THREE.SRGBColorSpace;
    const geo = new THREE.PlaneGeometry(widthM, (widthM * H) / W);
    this.mesh = new THREE.Mesh(geo, new THREE.MeshBasicMaterial({ map: this.texture, transparent: true, opacity: 0.95 }));
    parent.add(this.mesh);
    this.raycaster = new THREE.Raycaster();
    this.hover = null;
    this.status = '';
    this.lines = [];
    this.draw();
  }

  setText(status, lines) {
    if (status === this.status && lines.join('|') === this.lines.join('|')) return;
    this.status = status;
    this.lines = lines;
    this.draw();
  }

  cellRect(i) {
    const cw = W / COLS;
    return [(i % COLS) * cw + 4, HEAD + Math.floor(i / COLS) * CELL_H + 4, cw - 8, CELL_H - 8];
  }

  draw() {
    const c = this.ctx;
    c.fillStyle = '#1c2026';
    c.fillRect(0, 0, W, H);
    c.fillStyle = '#fff';
    c.font = '18px sans-serif';
    c.fillText(this.status.slice(0, 48), 8, 24);
    c.font = '14px sans-serif';
    c.fillStyle = '#bbb';
    c.fillText(this.lines.join('   ').slice(0, 64), 8, 50);
    PANEL_BUTTONS.forEach(([name, label], i) => {
      const [x, y, w, h] = this.cellRect(i);
      c.fillStyle = name === 'stop' ? '#c0392b' : (this.hover === name ? '#4a90d9' : '#3a414c');
      c.fillRect(x, y, w, h);
      c.fillStyle = '#fff';
      c.font = '20px sans-serif';
      c.fillText(label, x + 10, y + h / 2 + 7);
    });
    this.texture.needsUpdate = true;
  }

  // The button the controller's ray (an XR target-ray Object3D) points at, or null.
  pick(controller) {
    this.raycaster.setFromXRController(controller);
    const hit = this.raycaster.intersectObject(this.mesh, false)[0];
    let name = null;
    if (hit && hit.uv) {
      const px = hit.uv.x * W;
      const py = (1 - hit.uv.y) * H;
      PANEL_BUTTONS.forEach(([n], i) => {
        const [x, y, w, h] = this.cellRect(i);
        if (px >= x && px <= x + w && py >= y && py <= y + h) name = n;
      });
    }
    if (name !== this.hover) { this.hover = name; this.draw(); }
    return name;
  }

  // Room position of a button's centre (tests aim the emulated controller at it).
  buttonPosition(name) {
    const i = PANEL_BUTTONS.findIndex(([n]) => n === name);
    if (i < 0) return null;
    const [x, y, w, h] = this.cellRect(i);
    const p = this.mesh.geometry.parameters;
    const local = new THREE.Vector3(((x + w / 2) / W - 0.5) * p.width, (0.5 - (y + h / 2) / H) * p.height, 0);
    this.mesh.updateMatrixWorld(true);
    return local.applyMatrix4(this.mesh.matrixWorld);
  }
}
