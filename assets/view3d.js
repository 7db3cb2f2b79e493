// The 3-D view: vehicles, the leader reference, trails, the communication tree (coloured
// by link quality over the acoustic channel) and lost vehicles, drawn with three.js. The simulation's earth frame is NED (z down); three.js is
// y-up, so a point (x, y, z) is shown at (x, -z, y), which keeps the frame right-handed.

import * as THREE from 'three';
import { OrbitControls } from './vendor/OrbitControls.js';

const RENDER_MS = 100;
const TRAIL_POINTS = 3000; // 150 s of state frames at the default 20 Hz
const LEADER_COLOR = 0xffc857;
const TREE_COLOR = 0x4dd0e1;
const LOST_COLOR = 0xff4d4d;

// Link quality over the acoustic channel: the bands of the Foxglove scene's
// `signals::link_colour` (docs/foxglove.md), shared with the legend.
export const LINK_GOOD_RATIO = 0.9;
export const LINK_FAIR_RATIO = 0.5;
export const LINK_COLORS = { good: '#7ee081', fair: '#ffb347', poor: '#ff4d4d', down: '#8aa0b6' };

/** `good`, `fair`, `poor` or `down`: a link's band by its delivery ratio. */
export function linkQuality(link) {
  if (!link || !link.up) return 'down';
  if (link.delivery_ratio >= LINK_GOOD_RATIO) return 'good';
  return link.delivery_ratio >= LINK_FAIR_RATIO ? 'fair' : 'poor';
}

const linkKey = (a, b) => `${Math.min(a, b)}-${Math.max(a, b)}`;

/** A follower's colour, shared with the plots and the vehicle table. */
export function vehicleColor(id) {
  const palette = ['#6bb8ff', '#7ee081', '#ff9f6b', '#d58cff', '#ffe066', '#ff6b9a', '#5ee0d0', '#b0b8ff'];
  return palette[(id - 1 + palette.length) % palette.length];
}

function toThree(p, out = new THREE.Vector3()) {
  return out.set(p[0], -p[2], p[1]);
}

// NED-to-three change of basis: rows are three's x, y, z in NED coordinates.
const P = new THREE.Matrix4().set(1, 0, 0, 0, 0, 0, -1, 0, 0, 1, 0, 0, 0, 0, 0, 1);
const PT = P.clone().transpose();
const euler = new THREE.Euler();
const rot = new THREE.Matrix4();

// R = Rz(psi) Ry(theta) Rx(phi) (body to NED), expressed in three's axes.
function setAttitude(object, eta) {
  euler.set(eta[3], eta[4], eta[5], 'ZYX');
  rot.makeRotationFromEuler(euler);
  rot.premultiply(P).multiply(PT);
  object.quaternion.setFromRotationMatrix(rot);
}

class Trail {
  constructor(scene, color) {
    this.positions = new Float32Array(TRAIL_POINTS * 3);
    this.count = 0;
    this.geometry = new THREE.BufferGeometry();
    this.geometry.setAttribute('position', new THREE.BufferAttribute(this.positions, 3));
    this.geometry.setDrawRange(0, 0);
    this.line = new THREE.Line(this.geometry, new THREE.LineBasicMaterial({ color, transparent: true, opacity: 0.55 }));
    this.line.frustumCulled = false;
    scene.add(this.line);
  }

  push(v) {
    if (this.count === TRAIL_POINTS) {
      this.positions.copyWithin(0, 3);
      this.count -= 1;
    }
    this.positions.set([v.x, v.y, v.z], this.count * 3);
    this.count += 1;
    this.geometry.setDrawRange(0, this.count);
    this.geometry.attributes.position.needsUpdate = true;
  }

  clear() {
    this.count = 0;
    this.geometry.setDrawRange(0, 0);
  }
}

/** Creates the view in `container`; `update(stateFrame)` moves it, `reset()` empties it. */
export function createView(container) {
  let renderer;
  try {
    renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
  } catch (e) {
    const note = document.createElement('div');
    note.className = 'view-error';
    note.textContent = `3-D view unavailable (no WebGL: ${e.message}); the tree, table and plots still update.`;
    container.appendChild(note);
    return { kind: 'none', update() {}, reset() {}, fit() {}, setLinks() {} };
  }
  renderer.setPixelRatio(Math.min(window.devicePixelRatio || 1, 2));
  container.appendChild(renderer.domElement);

  const scene = new THREE.Scene();
  scene.background = new THREE.Color(0x0b1a2a);
  scene.fog = new THREE.Fog(0x0b1a2a, 60, 160);
  scene.add(new THREE.AmbientLight(0xffffff, 0.6));
  const sun = new THREE.DirectionalLight(0xffffff, 1.6);
  sun.position.set(10, 30, 10);
  scene.add(sun);

  const camera = new THREE.PerspectiveCamera(50, 1, 0.1, 500);
  camera.position.set(-12, 10, 15);
  const controls = new OrbitControls(camera, renderer.domElement);
  controls.target.set(0, 0, 0);

  // A horizontal grid under the leader, snapped to its cells so it reads as fixed ground.
  const grid = new THREE.GridHelper(80, 40, 0x2e4a66, 0x1b3048);
  scene.add(grid);

  const leader = new THREE.Mesh(
    new THREE.OctahedronGeometry(0.55),
    new THREE.MeshStandardMaterial({ color: LEADER_COLOR, emissive: 0x553300 }),
  );
  scene.add(leader);
  const leaderTrail = new Trail(scene, LEADER_COLOR);

  // Tree edges as thin cylinders: WebGL draws lines one pixel wide whatever the width
  // asked, too faint for the links that matter most here.
  const edgeGeometry = new THREE.CylinderGeometry(0.06, 0.06, 1, 8);
  const edgeMaterial = new THREE.MeshBasicMaterial({ color: TREE_COLOR });
  const qualityMaterials = Object.fromEntries(Object.entries(LINK_COLORS)
    .map(([q, c]) => [q, new THREE.MeshBasicMaterial({ color: new THREE.Color(c) })]));
  const edges = [];
  const up = new THREE.Vector3(0, 1, 0);
  const dir = new THREE.Vector3();
  // Each segment is [from, to] or, over the acoustic channel, [from, to, quality]; a tree
  // edge whose link is down is drawn dashed instead (downLines).
  function setEdges(segments) {
    while (edges.length < segments.length) {
      const m = new THREE.Mesh(edgeGeometry, edgeMaterial);
      scene.add(m);
      edges.push(m);
    }
    edges.forEach((m, i) => {
      const seg = segments[i];
      m.visible = !!seg && seg[2] !== 'down';
      if (!m.visible) return;
      const [from, to, quality] = seg;
      m.material = quality ? qualityMaterials[quality] : edgeMaterial;
      dir.copy(to).sub(from);
      const len = dir.length();
      m.position.copy(from).addScaledVector(dir, 0.5);
      m.scale.set(1, Math.max(len, 1e-3), 1);
      if (len > 1e-9) m.quaternion.setFromUnitVectors(up, dir.divideScalar(len));
    });
  }

  // Over the acoustic channel: the up links outside the tree, faint, coloured by quality;
  // the tree's edges that are down, grey and dashed.
  let links = null; // "a-b" -> link, or null on the ideal channel
  const sideLines = new THREE.LineSegments(
    new THREE.BufferGeometry(),
    new THREE.LineBasicMaterial({ vertexColors: true, transparent: true, opacity: 0.3 }),
  );
  const downLines = new THREE.LineSegments(
    new THREE.BufferGeometry(),
    new THREE.LineDashedMaterial({ color: new THREE.Color(LINK_COLORS.down), dashSize: 0.5, gapSize: 0.35 }),
  );
  for (const l of [sideLines, downLines]) {
    l.frustumCulled = false;
    l.visible = false;
    scene.add(l);
  }
  function setLinkLines(side, down) {
    const pts = side.flatMap(([from, to]) => [from, to]);
    sideLines.geometry.setFromPoints(pts);
    const colors = [];
    const c = new THREE.Color();
    for (const [, , q] of side) {
      c.set(LINK_COLORS[q]);
      colors.push(c.r, c.g, c.b, c.r, c.g, c.b);
    }
    sideLines.geometry.setAttribute('color', new THREE.Float32BufferAttribute(colors, 3));
    sideLines.visible = side.length > 0;
    downLines.geometry.setFromPoints(down.flatMap(([from, to]) => [from, to]));
    downLines.computeLineDistances();
    downLines.visible = down.length > 0;
  }

  const body = new THREE.ConeGeometry(0.35, 1.5, 16);
  body.rotateZ(-Math.PI / 2); // the cone's tip along the body's x (surge) axis
  const crossGeometry = new THREE.BufferGeometry().setFromPoints([
    new THREE.Vector3(-0.8, 0.8, 0), new THREE.Vector3(0.8, -0.8, 0),
    new THREE.Vector3(-0.8, -0.8, 0), new THREE.Vector3(0.8, 0.8, 0),
  ]);
  const ringGeometry = new THREE.TorusGeometry(0.75, 0.06, 8, 32);

  const vehicles = new Map(); // id -> { mesh, cross, ring, trail, material }
  function vehicle(id) {
    let v = vehicles.get(id);
    if (!v) {
      const color = new THREE.Color(vehicleColor(id));
      const material = new THREE.MeshStandardMaterial({ color });
      const mesh = new THREE.Mesh(body, material);
      const cross = new THREE.LineSegments(crossGeometry, new THREE.LineBasicMaterial({ color: LOST_COLOR }));
      const ring = new THREE.Mesh(ringGeometry, new THREE.MeshBasicMaterial({ color: 0xff9f1c }));
      cross.visible = false;
      ring.visible = false;
      scene.add(mesh, cross, ring);
      v = { mesh, cross, ring, material, color, trail: new Trail(scene, color) };
      vehicles.set(id, v);
    }
    return v;
  }

  function render() {
    renderer.render(scene, camera);
  }
  controls.addEventListener('change', render);

  function resize() {
    const w = container.clientWidth || 1;
    const h = container.clientHeight || 1;
    renderer.setSize(w, h, false);
    camera.aspect = w / h;
    camera.updateProjectionMatrix();
    render();
  }
  new ResizeObserver(resize).observe(container);
  resize();

  const leaderPos = new THREE.Vector3();
  const delta = new THREE.Vector3();
  const tmp = new THREE.Vector3();
  let frames = 0;

  function update(frame) {
    toThree(frame.leader, leaderPos);
    leader.position.copy(leaderPos);
    setAttitude(leader, frame.leader);
    leaderTrail.push(leaderPos);
    // Follow the leader: the camera keeps its offset, the user keeps their orbit.
    delta.copy(leaderPos).sub(controls.target);
    camera.position.add(delta);
    controls.target.copy(leaderPos);
    controls.update();
    grid.position.set(Math.round(leaderPos.x / 2) * 2, leaderPos.y - 8, Math.round(leaderPos.z / 2) * 2);

    const positions = new Map([[0, leaderPos.clone()]]);
    for (const s of frame.vehicles) {
      const v = vehicle(s.vehicle);
      toThree(s.eta, v.mesh.position);
      setAttitude(v.mesh, s.eta);
      positions.set(s.vehicle, v.mesh.position.clone());
      v.trail.push(v.mesh.position);
      const lost = !s.comm;
      v.material.color.set(lost ? 0x666666 : v.color);
      v.cross.visible = lost;
      v.cross.position.copy(v.mesh.position).add(tmp.set(0, 1.2, 0));
      v.cross.quaternion.copy(camera.quaternion); // always faces the viewer
      v.ring.visible = !!s.faulted;
      v.ring.position.copy(v.mesh.position);
      v.ring.quaternion.copy(camera.quaternion);
    }
    const segments = [];
    const inTree = new Set();
    for (const s of frame.vehicles) {
      if (s.parent === null || s.parent === undefined) continue;
      const from = positions.get(s.parent);
      if (!from) continue; // parent not subscribed
      const seg = [from, positions.get(s.vehicle)];
      if (links) {
        const key = linkKey(s.parent, s.vehicle);
        inTree.add(key);
        seg.push(linkQuality(links.get(key)));
      }
      segments.push(seg);
    }
    setEdges(segments);
    if (links) {
      const side = [];
      for (const [key, l] of links) {
        if (!l.up || inTree.has(key)) continue;
        const from = positions.get(l.a);
        const to = positions.get(l.b);
        if (from && to) side.push([from, to, linkQuality(l)]);
      }
      setLinkLines(side, segments.filter((s) => s[2] === 'down'));
    }
    frames += 1;
    scheduleRender();
  }

  // State frames come at up to 60 Hz; drawing each one would cost a software-rendered
  // browser most of a core, so the view redraws at most every RENDER_MS.
  let renderPending = false;
  let lastRender = 0;
  function scheduleRender() {
    if (renderPending) return;
    renderPending = true;
    const wait = Math.max(0, RENDER_MS - (performance.now() - lastRender));
    setTimeout(() => requestAnimationFrame(() => {
      renderPending = false;
      lastRender = performance.now();
      render();
    }), wait);
  }

  // Zooms out (or in) until every vehicle, drifting lost ones included, is in view;
  // the direction of view stays the user's.
  function fit() {
    let r = 5;
    for (const v of vehicles.values()) r = Math.max(r, v.mesh.position.distanceTo(controls.target));
    const distance = (r * 1.3) / Math.tan(THREE.MathUtils.degToRad(camera.fov / 2));
    dir.copy(camera.position).sub(controls.target).normalize();
    camera.position.copy(controls.target).addScaledVector(dir, distance);
    camera.far = Math.max(500, distance * 4);
    scene.fog.far = Math.max(160, distance * 3);
    camera.updateProjectionMatrix();
    controls.update();
    render();
  }

  function reset() {
    leaderTrail.clear();
    for (const v of vehicles.values()) {
      scene.remove(v.mesh, v.cross, v.ring, v.trail.line);
      v.trail.geometry.dispose();
    }
    vehicles.clear();
    setEdges([]);
    setLinks(null);
    render();
  }

  // The acoustic channel's links (the snapshot's `comms.links`), or null for none: the
  // next frame colours the tree by them.
  function setLinks(list) {
    links = list ? new Map(list.map((l) => [linkKey(l.a, l.b), l])) : null;
    if (!links) setLinkLines([], []);
  }

  return {
    kind: 'webgl',
    update,
    reset,
    fit,
    setLinks,
    get frames() {
      return frames;
    },
  };
}
