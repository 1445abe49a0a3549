// What the page draws in the world (robot base) frame: the live point cloud, the arm (the
// MuJoCo model's visual meshes, posed by the server), the gizmo gripper, proposed grasps and
// recorded waypoints. World: metres, z up; the room placement is the parent group's matrix.
import * as THREE from 'three';

export const GRASP_COLOURS = {
  initial: 0xff961e, pseudo: 0x28c850, demonstrated: 0x2878ff,
  'orientation-only': 0xa05ae6, manual: 0xe6e63c,
};

const STROKE = 0.085;

// Pose {position, wxyz} -> (Vector3, Quaternion).
export function applyPose(obj, position, wxyz) {
  obj.position.set(position[0], position[1], position[2]);
  obj.quaternion.set(wxyz[1], wxyz[2], wxyz[3], wxyz[0]);
}

// A simple parallel gripper in the TCP frame (fingers along x, approach +z): the same shape
// as webteleop.drawing.gripper_mesh.
export function gripperShape(width, material) {
  const g = new THREE.Group();
  const w = Math.min(Math.max(width, 0), STROKE);
  const t = 0.008;
  for (const side of [-1, 1]) {
    const f = new THREE.Mesh(new THREE.BoxGeometry(t, 0.02, 0.055), material);
    f.position.set(side * (w / 2 + t / 2), 0, -0.0225);
    g.add(f);
  }
  const palm = new THREE.Mesh(new THREE.BoxGeometry(w + 2 * t, 0.03, 0.02), material);
  palm.position.z = -0.06;
  const stem = new THREE.Mesh(new THREE.BoxGeometry(0.03, 0.03, 0.06), material);
  stem.position.z = -0.10;
  g.add(palm, stem);
  return g;
}

// The arm meshes: one set per pose source (the preview and the real arm).
export class ArmMeshes {
  constructor(parent, geometries, material) {
    this.meshes = geometries.map((geo) => {
      const m = new THREE.Mesh(geo, material);
      m.matrixAutoUpdate = true;
      parent.add(m);
      return m;
    });
  }

  // poses: [[x, y, z, qw, qx, qy, qz], ...] in mesh order.
  setPoses(poses) {
    const n = Math.min(poses.length, this.meshes.length);
    for (let i = 0; i < n; i++) {
      const p = poses[i];
      this.meshes[i].position.set(p[0], p[1], p[2]);
      this.meshes[i].quaternion.set(p[4], p[5], p[6], p[3]);
    }
  }
}

// Parse the server's mesh blob (webteleop.xr.armview): "XRM1", uint32 G, then per mesh
// uint32 V, uint32 F, float32[3V], uint32[3F].
export function parseMeshBlob(buf) {
  const dv = new DataView(buf);
  if (dv.getUint32(0, true) !== 0x314d5258) throw new Error('bad arm mesh blob');
  const g = dv.getUint32(4, true);
  let off = 8;
  const out = [];
  for (let i = 0; i < g; i++) {
    const nv = dv.getUint32(off, true);
    const nf = dv.getUint32(off + 4, true);
    off += 8;
    const verts = new Float32Array(buf.slice(off, off + 12 * nv));
    off += 12 * nv;
    const faces = new Uint32Array(buf.slice(off, off + 12 * nf));
    off += 12 * nf;
    const geo = new THREE.BufferGeometry();
    geo.setAttribute('position', new THREE.BufferAttribute(verts, 3));
    geo.setIndex(new THREE.BufferAttribute(faces, 1));
    geo.computeVertexNormals();
    out.push(geo);
  }
  return out;
}

export class PointCloud {
  constructor(parent, capacity, pointSize = 0.006) {
    this.capacity = capacity;
    this.geometry = new THREE.BufferGeometry();
    this.positions = new THREE.BufferAttribute(new Float32Array(3 * capacity), 3);
    this.colours = new THREE.BufferAttribute(new Uint8Array(3 * capacity), 3, true);
    this.positions.setUsage(THREE.DynamicDrawUsage);
    this.colours.setUsage(THREE.DynamicDrawUsage);
    this.geometry.setAttribute('position', this.positions);
    this.geometry.setAttribute('color', this.colours);
    this.geometry.setDrawRange(0, 0);
    const mat = new THREE.PointsMaterial({ size: pointSize, vertexColors: true, sizeAttenuation: true });
    this.points = new THREE.Points(this.geometry, mat);
    this.points.frustumCulled = false;
    parent.add(this.points);
    this.count = 0;
  }

  update(points, colours, n) {
    const m = Math.min(n, this.capacity);
    this.positions.array.set(points.subarray(0, 3 * m));
    this.colours.array.set(colours.subarray(0, 3 * m));
    this.positions.needsUpdate = true;
    this.colours.needsUpdate = true;
    this.geometry.setDrawRange(0, m);
    this.count = m;
  }
}

// Proposed grasps (colour = provenance; the selected object's stronger) and waypoints.
export class Markers {
  constructor(parent) {
    this.graspGroup = new THREE.Group();
    this.waypointGroup = new THREE.Group();
    parent.add(this.graspGroup, this.waypointGroup);
    this.grasps = [];
    this.waypoints = [];
  }

  static clear(group) {
    for (const c of [...group.children]) {
      group.remove(c);
      c.traverse((o) => { if (o.geometry) o.geometry.dispose(); });
    }
  }

  setGrasps(items, selected) {
    Markers.clear(this.graspGroup);
    this.grasps = items;
    for (const g of items) {
      const chosen = selected !== null && g.object_id === selected;
      const mat = new THREE.MeshStandardMaterial({
        color: GRASP_COLOURS[g.provenance] ?? 0x969696, transparent: true, opacity: chosen ? 0.95 : 0.5,
      });
      const shape = gripperShape(g.width, mat);
      applyPose(shape, g.position, g.wxyz);
      this.graspGroup.add(shape);
    }
  }

  setWaypoints(items) {
    Markers.clear(this.waypointGroup);
    this.waypoints = items;
    const pts = [];
    for (const w of items) {
      const axes = new THREE.AxesHelper(0.04);
      applyPose(axes, w.position, w.wxyz);
      this.waypointGroup.add(axes);
      const dot = new THREE.Mesh(new THREE.SphereGeometry(0.006),
        new THREE.MeshBasicMaterial({ color: w.gripper_closed ? 0xff3c3c : 0x3cff8c }));
      dot.position.set(...w.position);
      this.waypointGroup.add(dot);
      pts.push(new THREE.Vector3(...w.position));
    }
    if (pts.length >= 2) {
      const line = new THREE.Line(new THREE.BufferGeometry().setFromPoints(pts),
        new THREE.LineBasicMaterial({ color: 0xff3ca0 }));
      this.waypointGroup.add(line);
    }
  }
}
