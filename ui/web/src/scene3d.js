// The cell in 3D: table, areas, cubes, obstacles, place target, cameras'
// view cones, the robot (each link drawn from the convex hull of its real
// mesh, the twin's collision boxes as wireframes on request, the gripper;
// posed from joints), planned paths and collision marks. World frame: z up,
// metres.
import * as THREE from 'three';
import { OrbitControls } from 'three/examples/jsm/controls/OrbitControls.js';
import { ConvexGeometry } from 'three/addons/geometries/ConvexGeometry.js';
import { mergeVertices, toCreasedNormals } from 'three/addons/utils/BufferGeometryUtils.js';
import { forward } from './kinematics.js';

const COLORS = { ik: 0x1f6fd1, policy: 0xf08c00, ikbad: 0x999999, hit: 0xee0000 };

function webglAvailable() {
  try {
    const c = document.createElement('canvas');
    return !!(c.getContext('webgl2') || c.getContext('webgl'));
  } catch {
    return false;
  }
}

export class CellView {
  constructor(container) {
    this.container = container;
    this.scene = new THREE.Scene();
    this.scene.background = new THREE.Color(0xdde3e8);
    this.camera = new THREE.PerspectiveCamera(45, 1, 0.01, 20);
    this.camera.up.set(0, 0, 1);
    this.camera.position.set(0.95, -0.75, 0.75);
    this.webgl = webglAvailable();
    if (this.webgl) {
      this.renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
      this.renderer.setPixelRatio(window.devicePixelRatio || 1);
      container.appendChild(this.renderer.domElement);
      this.controls = new OrbitControls(this.camera, this.renderer.domElement);
      this.controls.target.set(0, 0.1, 0.1);
      this.controls.update();
      this.controls.addEventListener('change', () => { this.dirty = true; });
    }
    this.scene.add(new THREE.HemisphereLight(0xffffff, 0x667788, 1.6));
    const sun = new THREE.DirectionalLight(0xffffff, 1.4);
    sun.position.set(1, -1, 2);
    this.scene.add(sun);
    this.cellGroup = new THREE.Group();
    this.objects = new THREE.Group();
    this.robot = new THREE.Group();
    this.paths = new THREE.Group();
    this.scene.add(this.cellGroup, this.objects, this.robot, this.paths);
    this.linkGroups = [];
    this.fingers = [];
    this.hulls = null; // the links' hull points (from /api/robot/hulls)
    this.boxesShown = false;
    this.counts = { cubes: 0, obstacles: 0, ikSegments: 0, policySegments: 0, ikBad: 0, ikBadDashes: 0, collisions: 0, labels: 0, placed: 0, offPlan: 0 };
    this.renders = 0;
    this.ghost = null;
    window.addEventListener('resize', () => this.resize());
    this.resize();
    // draws only when something changed (software WebGL is costly on a
    // shared CPU), and after a draw waits as long as it took (the time to
    // the next frame), so a slow draw leaves the page half its time
    this.dirty = true;
    this.frames = 0;
    let drawnAt = null;
    let nextDrawAt = 0;
    const loop = (now) => {
      this.frames++;
      if (drawnAt !== null) {
        nextDrawAt = drawnAt + 2 * (now - drawnAt);
        drawnAt = null;
      }
      if (this.dirty && now >= nextDrawAt) {
        this.dirty = false;
        this.render();
        drawnAt = now;
      }
      requestAnimationFrame(loop);
    };
    requestAnimationFrame(loop);
  }

  resize() {
    const w = this.container.clientWidth || 800;
    const h = this.container.clientHeight || 600;
    this.camera.aspect = w / h;
    this.camera.updateProjectionMatrix();
    if (this.renderer) this.renderer.setSize(w, h, false);
    this.dirty = true;
  }

  render() {
    this.renders++;
    if (this.renderer) this.renderer.render(this.scene, this.camera);
  }

  // camera presets: 'top', 'front', 'side' (the default view: 'iso')
  preset(name) {
    const t = new THREE.Vector3(0, 0.1, 0.1);
    const p = { top: [0, 0.1, 1.6], front: [1.5, 0.1, 0.25], side: [0, -1.3, 0.25], iso: [0.95, -0.75, 0.75] }[name];
    if (!p) return;
    this.camera.position.set(...p);
    if (name === 'top') this.camera.position.x += 1e-4; // not straight down the up axis
    if (this.controls) {
      this.controls.target.copy(t);
      this.controls.update();
    } else {
      this.camera.lookAt(t);
    }
    this.view = name;
    this.dirty = true;
  }

  // a translucent copy of the robot that previews a planned motion (the
  // links and the gripper; not the collision boxes)
  buildGhost() {
    if (this.ghost) this.scene.remove(this.ghost);
    this.ghost = this.robot.clone(true);
    const boxes = [];
    this.ghost.traverse((o) => { if (o.userData.collisionBox !== undefined) boxes.push(o); });
    for (const b of boxes) b.removeFromParent();
    // pushed back a little: where it stands on the arm (the base), the arm is drawn
    const mat = new THREE.MeshStandardMaterial({ color: 0x33aaff, transparent: true, opacity: 0.35, depthWrite: false,
      polygonOffset: true, polygonOffsetFactor: 1, polygonOffsetUnits: 4 });
    this.ghost.traverse((o) => { if (o.isMesh) o.material = mat; });
    this.ghost.visible = false;
    this.scene.add(this.ghost);
    if (this.ghostJoints) this.ghostPose(this.ghostJoints);
    this.dirty = true;
  }

  // shows the ghost at joints `q` (null: hides it)
  ghostPose(q) {
    if (!this.ghost || !this.model) return;
    this.dirty = true;
    if (!q) {
      this.ghost.visible = false;
      this.ghostJoints = null;
      return;
    }
    this.placeLinks(this.ghost.children, q);
    this.ghost.visible = true;
    this.ghostJoints = q.slice();
  }

  setCell(cell, cameras) {
    this.dirty = true;
    this.cell = cell;
    this.cellGroup.clear();
    const t = cell.table;
    const [w, d] = [t.max_xy_m[0] - t.min_xy_m[0], t.max_xy_m[1] - t.min_xy_m[1]];
    const table = new THREE.Mesh(
      new THREE.BoxGeometry(w, d, 0.02),
      new THREE.MeshStandardMaterial({ color: 0xc8b89a }),
    );
    table.position.set((t.min_xy_m[0] + t.max_xy_m[0]) / 2, (t.min_xy_m[1] + t.max_xy_m[1]) / 2, -0.01);
    this.cellGroup.add(table);
    this.cellGroup.add(rectOutline(cell.picking_area, 0x2a7a2a));
    const ring = new THREE.Mesh(
      new THREE.RingGeometry(cell.place_success_radius_m * 0.6, cell.place_success_radius_m, 48),
      new THREE.MeshBasicMaterial({ color: 0xcc2288, side: THREE.DoubleSide }),
    );
    ring.position.set(cell.place_xy_m[0], cell.place_xy_m[1], 0.0008);
    this.cellGroup.add(ring);
    for (const c of cameras || []) {
      const pts = [];
      const a = new THREE.Vector3(...c.apex_m);
      const cs = c.corners_m.map((p) => new THREE.Vector3(...p));
      for (const p of cs) pts.push(a, p);
      for (let i = 0; i < 4; i++) pts.push(cs[i], cs[(i + 1) % 4]);
      const g = new THREE.BufferGeometry().setFromPoints(pts);
      this.cellGroup.add(new THREE.LineSegments(g, new THREE.LineBasicMaterial({ color: 0x7733aa })));
      const body = new THREE.Mesh(new THREE.BoxGeometry(0.04, 0.04, 0.04), new THREE.MeshStandardMaterial({ color: 0x333333 }));
      body.position.copy(a);
      this.cellGroup.add(body);
    }
  }

  // placed: ids of the cubes this session placed; world: the emulated
  // cell's standing cubes ({id, xy_m, bottom_z_m, yaw_rad}), drawn where the
  // world has them (a placed cube where it came to rest, a cube on another at
  // its height; a cube the planner's scene has elsewhere outlined there too).
  // Without a world the placed cubes are drawn stacked on the target.
  setScene(sceneData, selectedCube, placed = [], world = null) {
    this.dirty = true;
    this.objects.clear();
    this.cubeMeshes = new Map();
    const cell = this.cell;
    if (!cell) return;
    const [sx, sy, sz] = cell.cube_size_m;
    this.counts.cubes = sceneData.cubes.length;
    this.counts.obstacles = sceneData.obstacles.length;
    this.counts.labels = 0;
    this.counts.placed = placed.length;
    this.counts.offPlan = 0;
    const box = (color, emissive = 0x000000) => new THREE.Mesh(
      new THREE.BoxGeometry(sx, sy, sz),
      new THREE.MeshStandardMaterial({ color, emissive }),
    );
    const track = (m, id) => {
      m.userData.cube = id;
      m.updateMatrix();
      this.cubeMeshes.set(id, { mesh: m, home: m.matrix.clone() });
      this.objects.add(m);
    };
    if (world) {
      for (const c of world) {
        const isPlaced = placed.includes(c.id);
        const sel = c.id === selectedCube;
        const m = isPlaced ? box(0x2e9e4e) : box(sel ? 0xffcc00 : 0xd04040, sel ? 0x443300 : 0x000000);
        m.position.set(c.xy_m[0], c.xy_m[1], c.bottom_z_m + sz / 2);
        m.rotation.z = c.yaw_rad;
        track(m, c.id);
        this.addLabel(isPlaced ? `${c.id} placed` : String(c.id), m.position, sz);
        // where the planner's scene has it, when that is elsewhere
        const seen = sceneData.cubes.find((p) => p.id === c.id);
        if (seen && Math.hypot(seen.xy_m[0] - c.xy_m[0], seen.xy_m[1] - c.xy_m[1]) > 1e-3) {
          const o = new THREE.LineSegments(new THREE.EdgesGeometry(new THREE.BoxGeometry(sx, sy, sz)),
            new THREE.LineBasicMaterial({ color: 0xd04040 }));
          o.position.set(seen.xy_m[0], seen.xy_m[1], sz / 2);
          o.rotation.z = seen.yaw_rad;
          o.userData.plannedCube = c.id;
          this.objects.add(o);
          this.counts.offPlan++;
        }
      }
    } else {
      placed.forEach((id, k) => {
        const m = box(0x2e9e4e);
        m.position.set(cell.place_xy_m[0], cell.place_xy_m[1], sz / 2 + k * sz);
        this.objects.add(m);
        this.addLabel(`${id} placed`, m.position, sz);
      });
      for (const c of sceneData.cubes) {
        const sel = c.id === selectedCube;
        const m = box(sel ? 0xffcc00 : 0xd04040, sel ? 0x443300 : 0x000000);
        m.position.set(c.xy_m[0], c.xy_m[1], sz / 2);
        m.rotation.z = c.yaw_rad;
        track(m, c.id);
        this.addLabel(String(c.id), m.position, sz);
      }
    }
    for (const o of sceneData.obstacles) {
      const [sx, sy, sz] = cell.obstacle_size_m;
      const m = new THREE.Mesh(new THREE.BoxGeometry(sx, sy, sz), new THREE.MeshStandardMaterial({ color: 0x556070 }));
      m.position.set(o.xy_m[0], o.xy_m[1], sz / 2);
      m.rotation.z = o.yaw_rad;
      this.objects.add(m);
    }
  }

  // a text label floating above `at`
  addLabel(text, at, above) {
    const c = document.createElement('canvas');
    c.width = 128;
    c.height = 48;
    const g = c.getContext('2d');
    if (!g) return;
    g.fillStyle = 'rgba(255,255,255,0.85)';
    g.fillRect(0, 0, c.width, c.height);
    g.fillStyle = '#111';
    g.font = 'bold 30px sans-serif';
    g.textAlign = 'center';
    g.textBaseline = 'middle';
    g.fillText(text, c.width / 2, c.height / 2);
    const sprite = new THREE.Sprite(new THREE.SpriteMaterial({ map: new THREE.CanvasTexture(c), depthTest: false }));
    sprite.scale.set(0.04 * (c.width / c.height) * (text.length > 3 ? 1 : 0.6), 0.024, 1);
    sprite.position.set(at.x, at.y, at.z + above * 1.6);
    sprite.userData.label = text;
    this.objects.add(sprite);
    this.counts.labels++;
  }

  setRobot(model, cell) {
    this.dirty = true;
    this.model = model;
    this.robot.clear();
    this.linkGroups = [];
    for (let i = 0; i < 7; i++) {
      const g = new THREE.Group();
      g.matrixAutoUpdate = false;
      this.robot.add(g);
      this.linkGroups.push(g);
    }
    // each link's collision box (it contains the link's real mesh), in its
    // link frame, as the twin checks it (before its link margin): a wireframe
    const boxMat = new THREE.LineBasicMaterial({ color: 0xff5a00 });
    model.link_boxes.forEach((b, link) => {
      const size = [0, 1, 2].map((i) => b.max_m[i] - b.min_m[i]);
      if (size.some((v) => v <= 0)) return;
      const box = new THREE.LineSegments(new THREE.EdgesGeometry(new THREE.BoxGeometry(...size)), boxMat);
      box.position.set(...[0, 1, 2].map((i) => (b.max_m[i] + b.min_m[i]) / 2));
      box.userData.collisionBox = link;
      box.visible = this.boxesShown;
      this.linkGroups[link].add(box);
    });
    const gs = cell.gripper;
    const gmat = new THREE.MeshStandardMaterial({ color: 0x404448 });
    const palm = new THREE.Mesh(new THREE.BoxGeometry(...gs.palm_size_m), gmat);
    palm.position.set(0, 0, gs.palm_size_m[2] / 2);
    this.linkGroups[6].add(palm);
    this.fingers = [-1, 1].map(() => {
      const f = new THREE.Mesh(new THREE.BoxGeometry(...gs.finger_size_m), gmat);
      this.linkGroups[6].add(f);
      return f;
    });
    this.setOpening(gs.max_opening_m);
    if (this.hulls) this.addHulls();
    // the new links stand where the arm stands
    if (this.joints) this.placeLinks(this.linkGroups, this.joints);
  }

  // hulls: the body of /api/robot/hulls ({ links: [{ name, points_m: [x, y, z, ...] }] },
  // Link_0 .. Link_6 in their link frames)
  setHulls(hulls) {
    this.hulls = hulls;
    if (this.model) this.addHulls();
  }

  addHulls() {
    this.dirty = true;
    for (const g of this.linkGroups) {
      for (const o of g.children.filter((c) => c.userData.hull !== undefined)) g.remove(o);
    }
    const mat = new THREE.MeshStandardMaterial({ color: 0xeceeef, roughness: 0.45, metalness: 0.05 });
    this.hulls.links.forEach((l, link) => {
      const g = this.linkGroups[link];
      if (!g) return;
      const pts = [];
      for (let i = 0; i + 2 < l.points_m.length; i += 3) pts.push(new THREE.Vector3(l.points_m[i], l.points_m[i + 1], l.points_m[i + 2]));
      // smooth across the hull's small facets, sharp at its edges (a
      // cylinder's rim); indexed, so each corner is shaded once (software
      // WebGL is costly on a shared CPU)
      // (1 µm: the hull's nearest points are 10 µm apart)
      const geom = mergeVertices(toCreasedNormals(new ConvexGeometry(pts), Math.PI / 5), 1e-6);
      const mesh = new THREE.Mesh(geom, mat);
      mesh.userData.hull = link;
      g.add(mesh);
    });
  }

  // the collision boxes' wireframes on or off
  showBoxes(on) {
    this.boxesShown = !!on;
    for (const g of this.linkGroups) {
      for (const o of g.children) if (o.userData.collisionBox !== undefined) o.visible = this.boxesShown;
    }
    this.dirty = true;
  }

  // what the tests read: per link, its hull meshes and their distinct
  // vertices (link frame), its boxes; how far the groups stand from the
  // forward kinematics of the joints shown
  robotMeshes() {
    const links = this.linkGroups.map((g, link) => {
      const hulls = g.children.filter((c) => c.userData.hull !== undefined);
      const boxes = g.children.filter((c) => c.userData.collisionBox !== undefined);
      const seen = new Map();
      let triangles = 0;
      for (const h of hulls) {
        const p = h.geometry.attributes.position;
        triangles += (h.geometry.index ? h.geometry.index.count : p.count) / 3;
        for (let i = 0; i < p.count; i++) {
          const v = [p.getX(i), p.getY(i), p.getZ(i)];
          seen.set(v.join(','), v);
        }
      }
      return {
        link,
        hullMeshes: hulls.length,
        triangles,
        vertices: [...seen.values()],
        boxes: boxes.length,
        boxesVisible: boxes.filter((b) => b.visible).length,
      };
    });
    let poseError = null;
    if (this.model && this.joints) {
      const fk = forward(this.model, this.joints).links;
      poseError = Math.max(...this.linkGroups.map((g, i) => Math.max(...g.matrix.elements.map((e, k) => Math.abs(e - fk[i].elements[k])))));
    }
    const ghost = { hullMeshes: 0, boxes: 0 };
    if (this.ghost) {
      this.ghost.traverse((o) => {
        if (o.userData.hull !== undefined) ghost.hullMeshes++;
        if (o.userData.collisionBox !== undefined) ghost.boxes++;
      });
    }
    return { links, poseError, ghost };
  }

  setOpening(opening) {
    this.dirty = true;
    if (!this.cell) return;
    const gs = this.cell.gripper;
    const [t, , l] = gs.finger_size_m;
    this.fingers.forEach((f, i) => {
      const s = i === 0 ? -1 : 1;
      f.position.set(s * (opening / 2 + t / 2), 0, gs.palm_size_m[2] + l / 2);
    });
    this.opening = opening;
  }

  // the world pose of cube `id` where the scene put it (null: no such cube)
  cubeHome(id) {
    const c = this.cubeMeshes && this.cubeMeshes.get(id);
    return c ? c.home.clone() : null;
  }

  // where cube `id` is drawn: its centre, metres (null: not drawn)
  cubeAt(id) {
    const c = this.cubeMeshes && this.cubeMeshes.get(id);
    return c ? [c.mesh.position.x, c.mesh.position.y, c.mesh.position.z] : null;
  }

  // puts cube `id` at the world pose `m` (a held or placed cube)
  setCubeMatrix(id, m) {
    this.dirty = true;
    const c = this.cubeMeshes && this.cubeMeshes.get(id);
    if (!c) return;
    m.decompose(c.mesh.position, c.mesh.quaternion, c.mesh.scale);
  }

  pose(q) {
    if (!this.model) return;
    // an idle state with the same joints changes nothing: no redraw
    if (this.joints && this.joints.length === q.length && this.joints.every((a, i) => a === q[i])) return;
    this.dirty = true;
    this.placeLinks(this.linkGroups, q);
    this.joints = q.slice();
  }

  // puts link groups 0 .. 6 at their frames for joints `q`
  placeLinks(groups, q) {
    forward(this.model, q).links.forEach((m, i) => {
      const g = groups[i];
      if (!g) return;
      g.matrix.copy(m);
      g.matrixWorldNeedsUpdate = true;
    });
  }

  // task: a recorded task (trajectory with segment and made_by per point).
  drawTask(task) {
    this.dirty = true;
    this.paths.clear();
    this.counts.ikSegments = 0;
    this.counts.policySegments = 0;
    this.counts.ikBad = 0;
    this.counts.ikBadDashes = 0;
    this.counts.collisions = 0;
    if (!task) return;
    // a tube along the TCP positions (WebGL draws lines one pixel wide)
    const line = (pts, color, dashed) => {
      const vs = pts.map((p) => new THREE.Vector3(...p));
      const path = new THREE.CurvePath();
      for (let i = 0; i + 1 < vs.length; i++) {
        if (vs[i].distanceTo(vs[i + 1]) > 1e-6) path.add(new THREE.LineCurve3(vs[i], vs[i + 1]));
      }
      if (!path.curves.length) return;
      const g = new THREE.TubeGeometry(path, Math.max(8, path.curves.length * 4), dashed ? 0.0015 : 0.0025, 6, false);
      const m = new THREE.MeshBasicMaterial({ color, transparent: dashed, opacity: dashed ? 0.6 : 1 });
      this.paths.add(new THREE.Mesh(g, m));
    };
    // dashes: 12 mm drawn, 8 mm left out, along the path's length
    const dashed = (pts, color) => {
      const vs = pts.map((p) => new THREE.Vector3(...p));
      const [on, off] = [0.012, 0.008];
      let dash = [];
      let pos = 0; // arc length within the current on+off period
      const emit = () => {
        if (dash.length > 1) {
          line(dash.map((v) => [v.x, v.y, v.z]), color, false);
          this.counts.ikBadDashes++;
        }
        dash = [];
      };
      for (let i = 0; i + 1 < vs.length; i++) {
        const a = vs[i];
        const b = vs[i + 1];
        const len = a.distanceTo(b);
        let u = 0;
        while (u < len) {
          const drawing = pos < on;
          const left = (drawing ? on : on + off) - pos;
          const step = Math.min(left, len - u);
          const p0 = a.clone().lerp(b, u / len);
          const p1 = a.clone().lerp(b, (u + step) / len);
          if (drawing) {
            if (!dash.length) dash.push(p0);
            dash.push(p1);
          }
          u += step;
          pos += step;
          if (drawing && pos >= on) emit();
          if (pos >= on + off) pos = 0;
        }
      }
      emit();
    };
    if (task.ik_trajectory && task.ik_trajectory.length) {
      dashed(task.ik_trajectory.map((p) => p.tcp_m), COLORS.ikbad);
      this.counts.ikBad = 1;
    }
    // one polyline per run of points made by the same method (joined at the seams)
    const traj = task.trajectory || [];
    let run = [];
    let by = null;
    const flush = () => {
      if (run.length > 1) {
        line(run, by === 'policy' ? COLORS.policy : COLORS.ik, false);
        if (by === 'policy') this.counts.policySegments++;
        else this.counts.ikSegments++;
      }
    };
    for (const p of traj) {
      if (by !== null && p.made_by !== by) {
        flush();
        run = [run[run.length - 1]];
      }
      by = p.made_by;
      run.push(p.tcp_m);
    }
    flush();
    const hits = [];
    if (task.ik_collision) hits.push(task.ik_collision);
    if (task.screening && task.screening.result === 'collision') hits.push(task.screening);
    for (const h of hits) {
      const s = new THREE.Mesh(new THREE.SphereGeometry(0.012, 16, 12), new THREE.MeshBasicMaterial({ color: COLORS.hit }));
      s.position.set(...h.tcp_m);
      this.paths.add(s);
      this.counts.collisions++;
    }
  }
}

function rectOutline(r, color) {
  const [x0, y0] = r.min_xy_m;
  const [x1, y1] = r.max_xy_m;
  const z = 0.0005;
  const pts = [
    [x0, y0], [x1, y0], [x1, y1], [x0, y1], [x0, y0],
  ].map(([x, y]) => new THREE.Vector3(x, y, z));
  return new THREE.Line(new THREE.BufferGeometry().setFromPoints(pts), new THREE.LineBasicMaterial({ color }));
}
