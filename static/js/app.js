// The WebXR page: one client of the shared TeleopSession (through webteleop.xr.bridge).
// Room frame = the XR local-floor space (y up); world = robot base (z up). The robot base is
// placed in the room once (default, or Recentre: at the left controller, facing along the
// headset's heading) and stays put; the placement is kept in localStorage.
import * as THREE from 'three';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';
import { Connection } from './net.js';
import { Controllers } from './xrinput.js';
import { Panel } from './panel.js';
import { ArmMeshes, Markers, PointCloud, applyPose, gripperShape, parseMeshBlob } from './robot.js';

const ACTIONS = ['initialize', 'search', 'execute', 'back', 'move', 'simulate_all',
  'record_waypoint', 'clear_waypoints', 'stop'];
const STORE_KEY = 'teleograsp.T_room_world';
export const DEFAULT_EYE = new THREE.Vector3(0, 1.6, 0);
export const PANEL_POSITION = new THREE.Vector3(-0.32, 1.3, -0.75);

// Robot base 0.75 m up, 0.45 m ahead of the room origin; world x points away from the user.
export function defaultPlacement() {
  return roomFromBase(new THREE.Vector3(0, 0.75, -0.45), new THREE.Vector3(0, 0, -1));
}

// T_room_world with the base at `origin` (room) and world x along the horizontal `forward`.
export function roomFromBase(origin, forward) {
  const up = new THREE.Vector3(0, 1, 0);
  const x = new THREE.Vector3(forward.x, 0, forward.z).normalize();
  const y = new THREE.Vector3().crossVectors(up, x);
  return new THREE.Matrix4().makeBasis(x, y, up).setPosition(origin);
}

export class App {
  constructor(params) {
    this.params = params;
    this.state = { preview: null, waypoints: [], grasps: { items: [], selected: null, objects: 0 },
      status: '', level: 'info', control: null, arm: null, welcome: null, errors: [] };
    this.stats = { renderFrames: 0, cloudFrames: 0, cloudPoints: 0, previews: 0, cloudTimes: [] };
    this.clutch = null;

    // ?aa=0 turns multisampling off (software GL in tests spends most of a frame on it).
    const r = this.renderer = new THREE.WebGLRenderer({ antialias: params.get('aa') !== '0', alpha: true,
      preserveDrawingBuffer: params.has('emulate') });
    r.setPixelRatio(Math.min(window.devicePixelRatio, 2));
    r.setSize(window.innerWidth, window.innerHeight);
    r.xr.enabled = true;
    r.xr.setReferenceSpaceType('local-floor');
    document.body.appendChild(r.domElement);

    const scene = this.scene = new THREE.Scene();
    this.background = new THREE.Color(0x2a2f36);
    scene.background = this.background;
    scene.add(new THREE.HemisphereLight(0xffffff, 0x444444, 2.0));
    const sun = new THREE.DirectionalLight(0xffffff, 1.5);
    sun.position.set(1, 3, 2);
    scene.add(sun);
    this.floor = new THREE.GridHelper(6, 30, 0x555555, 0x3a3a3a);
    scene.add(this.floor);

    this.camera = new THREE.PerspectiveCamera(60, window.innerWidth / window.innerHeight, 0.02, 50);
    this.camera.position.set(0.55, 1.45, 0.35);
    this.orbit = new OrbitControls(this.camera, r.domElement);
    this.orbit.target.set(0, 0.8, -0.6);
    this.orbit.update();

    this.world = new THREE.Group();
    this.world.matrixAutoUpdate = false;
    scene.add(this.world);
    this.setPlacement(this.loadPlacement());
    const table = new THREE.Mesh(new THREE.PlaneGeometry(1.2, 1.2),
      new THREE.MeshStandardMaterial({ color: 0x8a7a66, transparent: true, opacity: 0.35 }));
    table.position.set(0.4, 0, -0.001);
    this.world.add(table);

    this.cloud = new PointCloud(this.world, 60000);
    this.markers = new Markers(this.world);
    this.gizmoMat = new THREE.MeshStandardMaterial({ color: 0x3cd070, transparent: true, opacity: 0.8 });
    this.gizmo = gripperShape(0.085, this.gizmoMat);
    this.world.add(this.gizmo);
    this.gizmoClosed = gripperShape(0.01, this.gizmoMat);
    this.gizmoClosed.visible = false;
    this.world.add(this.gizmoClosed);
    this.previewArm = null;
    this.twinArm = null;

    // In view at the default head pose (standing at the room origin, eyes 1.6 m up, looking
    // along -z): left of the robot, a little below eye height, facing the eyes.
    this.panel = new Panel(scene);
    this.panel.mesh.position.copy(PANEL_POSITION);
    this.panel.mesh.lookAt(DEFAULT_EYE);
    this.controllers = new Controllers(r, scene);

    this.bindHud();
    const proto = location.protocol === 'https:' ? 'wss' : 'ws';
    this.conn = new Connection(`${proto}://${location.host}/xr/ws`, {
      open: () => this.onOpen(), close: () => this.setText('conn', 'disconnected'),
      message: (m) => this.onMessage(m), cloud: (p, c, n) => this.onCloud(p, c, n),
    });
    window.addEventListener('resize', () => this.resize());
    r.xr.addEventListener('sessionstart', () => this.onSessionStart());
    r.xr.addEventListener('sessionend', () => { scene.background = this.background; this.floor.visible = true; });
    r.setAnimationLoop((t, frame) => this.frame(t, frame));
    this.checkXR();
  }

  // ------------------------------------------------------------------ placement
  loadPlacement() {
    try {
      const a = JSON.parse(localStorage.getItem(STORE_KEY) || 'null');
      if (Array.isArray(a) && a.length === 16) return new THREE.Matrix4().fromArray(a);
    } catch (e) { /* fall back */ }
    return defaultPlacement();
  }

  setPlacement(T_room_world) {
    this.T_room_world = T_room_world.clone();
    this.T_world_room = T_room_world.clone().invert();
    this.world.matrix.copy(T_room_world);
    this.world.matrixWorldNeedsUpdate = true;
  }

  recentre() {
    const grip = this.controllers.gripMatrix('left');
    if (!grip) { this.note('recentre: the left controller is not tracked'); return; }
    const origin = new THREE.Vector3().setFromMatrixPosition(grip);
    const head = this.renderer.xr.getCamera();
    const forward = new THREE.Vector3(0, 0, -1).applyQuaternion(head.getWorldQuaternion(new THREE.Quaternion()));
    if (Math.hypot(forward.x, forward.z) < 1e-3) forward.set(0, 0, -1);
    this.setPlacement(roomFromBase(origin, forward));
    localStorage.setItem(STORE_KEY, JSON.stringify(this.T_room_world.toArray()));
    this.clutch = null;
    this.note('robot base placed at the left controller');
  }

  // ------------------------------------------------------------------ commands
  command(name) {
    const s = this.state;
    if (name === 'take_control' || name === 'release_control') this.conn.send({ type: name });
    else if (ACTIONS.includes(name)) this.conn.send({ type: 'action', name });
    else if (name === 'gripper') this.conn.send({ type: 'gripper', closed: !(s.preview && s.preview.gripper_closed) });
    else if (name === 'live') this.conn.send({ type: 'live', on: !(s.control && s.control.live) });
    else if (name === 'follow') {
      const mode = s.preview && s.preview.follow_mode === 'pose' ? 'position' : 'pose';
      this.conn.send({ type: 'follow_mode', mode });
    } else if (name === 'next_object') {
      const n = s.grasps.objects;
      if (n > 0) this.conn.send({ type: 'select', index: s.grasps.selected === null ? 0 : (s.grasps.selected + 1) % n });
    } else if (name === 'save') {
      const label = (document.getElementById('label').value || 'object').trim();
      this.conn.send({ type: 'save', label });
    } else if (name === 'recentre') this.recentre();
  }

  bindHud() {
    for (const b of document.querySelectorAll('#hud button[data-cmd]')) {
      b.addEventListener('click', () => {
        if (b.dataset.cmd === 'take_control') this.sendToken();
        this.command(b.dataset.cmd);
      });
    }
    document.getElementById('enter-vr').addEventListener('click', () => this.enter('immersive-vr'));
    document.getElementById('enter-ar').addEventListener('click', () => this.enter('immersive-ar'));
  }

  sendToken() {
    const t = document.getElementById('token').value.trim() || this.params.get('token');
    if (t) this.conn.send({ type: 'auth', token: t });
  }

  async checkXR() {
    if (!navigator.xr) return;
    for (const [mode, id] of [['immersive-vr', 'enter-vr'], ['immersive-ar', 'enter-ar']]) {
      try {
        if (await navigator.xr.isSessionSupported(mode)) document.getElementById(id).disabled = false;
      } catch (e) { /* not offered */ }
    }
  }

  async enter(mode) {
    const session = await navigator.xr.requestSession(mode, { optionalFeatures: ['local-floor'] });
    this.xrMode = mode;
    await this.renderer.xr.setSession(session);
  }

  onSessionStart() {
    const ar = this.xrMode === 'immersive-ar';
    this.scene.background = ar ? null : this.background;
    this.floor.visible = !ar;
  }

  // ------------------------------------------------------------------ server messages
  onOpen() {
    this.setText('conn', 'connected');
    const hello = { type: 'hello', client: 'webxr' };
    const token = this.params.get('token');
    if (token) hello.token = token;
    this.conn.send(hello);
    if (!this.params.has('viewer')) this.conn.send({ type: 'take_control' });
  }

  onMessage(m) {
    const s = this.state;
    if (m.type === 'welcome') { s.welcome = m; this.loadArm(m.mesh_url); }
    else if (m.type === 'preview') this.onPreview(m);
    else if (m.type === 'arm') { s.arm = m; if (this.twinArm) this.twinArm.setPoses(m.meshes); this.updatePreviewVisibility(); }
    else if (m.type === 'waypoints') { s.waypoints = m.items; this.markers.setWaypoints(m.items); }
    else if (m.type === 'grasps') { s.grasps = m; this.markers.setGrasps(m.items, m.selected); }
    else if (m.type === 'status') { s.status = m.message; s.level = m.level; this.setText('status', m.message); }
    else if (m.type === 'state') { s.control = m; this.setText('ctl', m.you ? '(you have control)' : `(viewer${m.holder ? `; ${m.holder} has control` : ''})`); }
    else if (m.type === 'error') { s.errors.push(m.message); if (s.errors.length > 50) s.errors.shift(); }
    this.refreshPanel();
  }

  onPreview(m) {
    this.state.preview = m;
    this.stats.previews++;
    const closed = m.preview_gripper_closed;
    applyPose(this.gizmo, m.target.position, m.target.wxyz);
    applyPose(this.gizmoClosed, m.target.position, m.target.wxyz);
    this.gizmo.visible = !closed;
    this.gizmoClosed.visible = closed;
    this.gizmoMat.color.set(m.target_ok ? 0x3cd070 : 0xe04040);
    if (this.previewArm) this.previewArm.setPoses(m.meshes);
    this.updatePreviewVisibility();
  }

  // The translucent preview arm is hidden while it sits exactly on the real arm.
  updatePreviewVisibility() {
    const p = this.state.preview;
    const a = this.state.arm;
    if (!this.previewArm || !p) return;
    const same = !!a && p.q.every((q, i) => Math.abs(q - a.q[i]) < 1e-3)
      && p.preview_gripper_closed === (a.gripper_width < 0.04);
    for (const m of this.previewArm.meshes) m.visible = !same;
  }

  onCloud(points, colours, n) {
    this.cloud.update(points, colours, n);
    this.stats.cloudFrames++;
    this.stats.cloudPoints = n;
    this.stats.cloudTimes.push(performance.now());
    if (this.stats.cloudTimes.length > 600) this.stats.cloudTimes.shift();
    this.refreshPanel();  // the counters follow the cloud that is drawn
  }

  async loadArm(url) {
    if (this.previewArm) return;
    const buf = await (await fetch(url)).arrayBuffer();
    const geos = parseMeshBlob(buf);
    this.twinArm = new ArmMeshes(this.world, geos, new THREE.MeshLambertMaterial({ color: 0xb8bcc4 }));
    this.previewArm = new ArmMeshes(this.world, geos, new THREE.MeshLambertMaterial({ color: 0x59a6ff, transparent: true, opacity: 0.35, depthWrite: false }));
    if (this.state.arm) this.twinArm.setPoses(this.state.arm.meshes);
    if (this.state.preview) this.previewArm.setPoses(this.state.preview.meshes);
    this.armLoaded = true;
  }

  // ------------------------------------------------------------------ per frame
  frame() {
    this.stats.renderFrames++;
    if (this.renderer.xr.isPresenting) {
      this.controllers.poll((hand, button, down) => this.onButton(hand, button, down));
      const left = this.controllers.hands.left;
      if (left) this.panel.pick(left.ray);
      this.follow();
    }
    this.renderer.render(this.scene, this.camera);
  }

  onButton(hand, button, down) {
    if (hand === 'right') {
      if (button === 'squeeze') this.clutch = down ? this.startClutch() : null;
      else if (!down) return;
      else if (button === 'trigger') this.command('gripper');
      else if (button === 'primary') this.command('record_waypoint');
      else if (button === 'secondary') this.command('follow');
    } else if (hand === 'left' && down) {
      if (button === 'trigger' && this.panel.hover) this.command(this.panel.hover);
      else if (button === 'primary') this.command('recentre');
      else if (button === 'secondary') this.command('stop');
    }
  }

  controllerInWorld(hand) {
    const m = this.controllers.gripMatrix(hand);
    return m ? this.T_world_room.clone().multiply(m) : null;
  }

  // Squeeze held: the gizmo follows the right controller's motion from where both were
  // when the squeeze was pressed (the server holds the orientation in position mode).
  startClutch() {
    const C0 = this.controllerInWorld('right');
    const p = this.state.preview;
    if (!C0 || !p) return null;
    const q0 = new THREE.Quaternion(p.target.wxyz[1], p.target.wxyz[2], p.target.wxyz[3], p.target.wxyz[0]);
    return { C0, p0: new THREE.Vector3(...p.target.position), q0,
      qc0inv: new THREE.Quaternion().setFromRotationMatrix(C0).invert() };
  }

  follow() {
    const k = this.clutch;
    if (!k) return;
    const C = this.controllerInWorld('right');
    if (!C) return;
    const dp = new THREE.Vector3().setFromMatrixPosition(C).sub(new THREE.Vector3().setFromMatrixPosition(k.C0));
    const p = k.p0.clone().add(dp);
    const qc = new THREE.Quaternion().setFromRotationMatrix(C);
    const q = qc.multiply(k.qc0inv).multiply(k.q0).normalize();
    const key = `${p.x.toFixed(5)},${p.y.toFixed(5)},${p.z.toFixed(5)},${q.x.toFixed(4)},${q.y.toFixed(4)},${q.z.toFixed(4)}`;
    if (key === this.lastSent) return;
    this.lastSent = key;
    this.conn.sendPose([p.x, p.y, p.z], [q.w, q.x, q.y, q.z]);
  }

  // ------------------------------------------------------------------ text
  setText(id, text) {
    const el = document.getElementById(id);
    if (el) el.textContent = text;
  }

  note(text) { this.state.status = text; this.setText('status', text); this.refreshPanel(); }

  refreshPanel() {
    const s = this.state;
    const lines = [
      s.control && s.control.you ? 'control: you' : 'viewer',
      `mode: ${s.preview ? s.preview.follow_mode : '?'}`,
      `gripper: ${s.preview && s.preview.gripper_closed ? 'closed' : 'open'}`,
      `waypoints: ${s.waypoints.length}`, `grasps: ${s.grasps.items.length}`,
    ];
    this.panel.setText(s.status || '', lines);
    this.setText('info', lines.join(' · ') + ` · cloud ${this.stats.cloudPoints} pts`);
  }

  resize() {
    this.camera.aspect = window.innerWidth / window.innerHeight;
    this.camera.updateProjectionMatrix();
    this.renderer.setSize(window.innerWidth, window.innerHeight);
  }
}
