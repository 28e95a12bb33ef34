// The 3D view: the liquid surface of one frame (the OBJ or PLY the job wrote), the job's
// obstacles at that frame's time and the domain box, with orbit controls. three.js r111 comes
// from Debian's libjs-three, vendored into the install by web/CMakeLists.txt.
import {getBlob} from "./api.js";
import {el} from "./dom.js";

const THREE_URL = "/ui/vendor/three/build/three.module.js";
// Surface meshes kept for scrubbing back and forth; older ones are freed (a long job's meshes
// would otherwise all stay in GPU and JS memory).
const MESH_CACHE = 16;
const deg = Math.PI / 180;

async function loadThree() {
  const [THREE, {OrbitControls}, {OBJLoader}, {PLYLoader}, {STLLoader}] = await Promise.all([
    import(THREE_URL),
    import("/ui/vendor/three/examples/jsm/controls/OrbitControls.js"),
    import("/ui/vendor/three/examples/jsm/loaders/OBJLoader.js"),
    import("/ui/vendor/three/examples/jsm/loaders/PLYLoader.js"),
    import("/ui/vendor/three/examples/jsm/loaders/STLLoader.js"),
  ]);
  return {THREE, OrbitControls, OBJLoader, PLYLoader, STLLoader};
}

/**
 * A mesh file as a three.js object with `material`. The format is the one the server typed it
 * as (the daemon checked it on upload, by the part's file name, which need not be the scene's).
 */
async function parseMesh(lib, blob, material) {
  const {THREE, OBJLoader, PLYLoader, STLLoader} = lib;
  const type = blob.type.split(";")[0].trim();
  if (type === "model/obj") {
    const group = new OBJLoader().parse(await blob.text());
    group.traverse((c) => {
      if (!c.isMesh) return;
      c.material = material;
      if (!c.geometry.attributes.normal) c.geometry.computeVertexNormals();
    });
    return group;
  }
  let geometry;
  if (type === "model/stl") geometry = new STLLoader().parse(await blob.arrayBuffer());
  else if (type === "application/x-ply") geometry = new PLYLoader().parse(await blob.arrayBuffer());
  else throw new Error(`unknown mesh type '${type}'`);
  // STL's facet normals are often zero or stale (exporters may write "facet normal 0 0 0"): a
  // black mesh. The faces say which way they point; PLY without normals needs them too.
  if (type === "model/stl" || !geometry.attributes.normal) geometry.computeVertexNormals();
  return new THREE.Mesh(geometry, material);
}

const vec = (a, d = [0, 0, 0]) => (Array.isArray(a) && a.length === 3 ? a : d);

/** The rigid pose of an obstacle at time t (solver/shapes/RigidMotion.cpp, same rules). */
function pose(THREE, transform, motion, t) {
  const tr = transform || {};
  const euler = (r) => new THREE.Euler(r[0] * deg, r[1] * deg, r[2] * deg, "ZYX");
  let translate = vec(tr.translate);
  let rotation = new THREE.Quaternion().setFromEuler(euler(vec(tr.rotate_deg)));
  const type = motion && motion.type;
  if (type === "linear") {
    const v = vec(motion.velocity);
    translate = translate.map((x, i) => x + v[i] * t);
    const w = new THREE.Vector3(...vec(motion.angular_velocity_deg)).multiplyScalar(deg * t);
    const angle = w.length();
    if (angle > 0) rotation = new THREE.Quaternion().setFromAxisAngle(w.normalize(), angle).multiply(rotation);
  } else if (type === "keyframes" && Array.isArray(motion.keys) && motion.keys.length) {
    const keys = [...motion.keys].sort((a, b) => a.t - b.t);
    let r;
    if (t <= keys[0].t) {
      translate = vec(keys[0].translate);
      r = vec(keys[0].rotate_deg);
    } else if (t >= keys[keys.length - 1].t) {
      translate = vec(keys[keys.length - 1].translate);
      r = vec(keys[keys.length - 1].rotate_deg);
    } else {
      const hi = keys.findIndex((k) => k.t > t);
      const lo = keys[hi - 1];
      const span = keys[hi].t - lo.t;
      const f = span > 0 ? (t - lo.t) / span : 1;
      const mix = (a, b) => vec(a).map((x, i) => x + f * (vec(b)[i] - x));
      translate = mix(lo.translate, keys[hi].translate);
      r = mix(lo.rotate_deg, keys[hi].rotate_deg);
    }
    rotation = new THREE.Quaternion().setFromEuler(euler(r));
  }
  return {translate, rotation};
}

export class SurfaceView {
  constructor(jobId) {
    this.jobId = jobId;
    this.canvas = el("canvas", {class: "view3d", id: "view3d", width: "640", height: "420"});
    this.message = el("p", {class: "muted view-message", id: "view3d-message"}, "loading the 3D view…");
    this.root = el("div", {class: "view-box"}, this.canvas, this.message);
    this.meshCache = new Map();
    this.shown = null;
    this.ready = this.init().catch((e) => {
      this.message.textContent = `The 3D view is unavailable: ${e.message}`;
      this.failed = true;
    });
  }

  async init() {
    const lib = await loadThree();
    // The page may have been left while three.js loaded: no context to make and leak.
    if (this.disposed) throw new Error("the view was closed");
    const {THREE, OrbitControls} = lib;
    this.lib = lib;
    // preserveDrawingBuffer: the picture can be read back (tests, "save image as").
    this.renderer = new THREE.WebGLRenderer({canvas: this.canvas, antialias: true, preserveDrawingBuffer: true});
    this.renderer.setPixelRatio(window.devicePixelRatio || 1);
    this.renderer.setClearColor(0x1d2430);
    this.scene = new THREE.Scene();
    this.camera = new THREE.PerspectiveCamera(40, 640 / 420, 0.001, 1000);
    this.scene.add(new THREE.HemisphereLight(0xffffff, 0x445566, 0.8));
    const sun = new THREE.DirectionalLight(0xffffff, 0.7);
    sun.position.set(1, 2, 1.5);
    this.scene.add(sun);
    this.liquid = new THREE.Group();
    this.obstacles = new THREE.Group();
    this.scene.add(this.liquid, this.obstacles);
    this.controls = new OrbitControls(this.camera, this.canvas);
    this.controls.addEventListener("change", () => this.render());
    this.resize();
    this.resizeObserver = new ResizeObserver(() => this.resize());
    this.resizeObserver.observe(this.canvas);
  }

  resize() {
    if (!this.renderer) return;
    const w = this.canvas.clientWidth || 640;
    const h = this.canvas.clientHeight || 420;
    this.renderer.setSize(w, h, false);
    this.camera.aspect = w / h;
    this.camera.updateProjectionMatrix();
    this.render();
  }

  render() {
    if (this.renderer) this.renderer.render(this.scene, this.camera);
  }

  /** The domain box and the camera around it; the obstacles' shapes (drawn per frame). */
  setScene(sceneJson) {
    this.sceneDone = this.buildScene(sceneJson).catch((e) => {
      this.message.textContent = `The scene cannot be drawn: ${e.message}`;
    });
    return this.sceneDone;
  }

  /** The shape of an obstacle that is a mesh: shipped with the page, or uploaded with the job. */
  async obstacleMesh(name, material) {
    const builtin = name.startsWith("builtin:");
    const blob = builtin
      ? await fetch(`/ui/builtin/${encodeURIComponent(name.slice("builtin:".length))}.obj`)
        .then((res) => {
          if (!res.ok) throw new Error(`HTTP ${res.status}`);
          return res.blob();
        })
      : await getBlob(`/v1/jobs/${encodeURIComponent(this.jobId)}/inputs/${encodeURIComponent(name)}`);
    return parseMesh(this.lib, blob, material);
  }

  async buildScene(sceneJson) {
    await this.ready;
    if (this.failed) return;
    const {THREE} = this.lib;
    this.sceneJson = sceneJson;
    this.zUp = sceneJson.output && sceneJson.output.up_axis === "z";
    const d = sceneJson.domain || {};
    const lo = new THREE.Vector3(...vec(d.min));
    const hi = new THREE.Vector3(...vec(d.max, [1, 1, 1]));
    const box = new THREE.Box3(lo, hi);
    this.scene.add(new THREE.Box3Helper(box, 0x8896a8));
    const centre = box.getCenter(new THREE.Vector3());
    const size = box.getSize(new THREE.Vector3()).length();
    this.controls.target.copy(centre);
    this.camera.position.copy(centre).add(new THREE.Vector3(0.9, 0.7, 1.3).multiplyScalar(size));
    this.camera.near = size / 1000;
    this.camera.far = size * 100;
    this.camera.updateProjectionMatrix();
    this.controls.update();

    const material = new THREE.MeshStandardMaterial({color: 0xb8a88a, roughness: 0.8});
    this.obstacleParts = [];
    const problems = [];
    for (const [i, o] of (sceneJson.obstacles || []).entries()) {
      const body = new THREE.Group();  // the body frame: scale here, pose on the outer group
      const s = o.transform && o.transform.scale;
      body.scale.set(...(Array.isArray(s) ? s : [s || 1, s || 1, s || 1]));
      if (o.shape === "box") {
        const a = vec(o.min);
        const b = vec(o.max, [1, 1, 1]);
        const m = new THREE.Mesh(new THREE.BoxGeometry(b[0] - a[0], b[1] - a[1], b[2] - a[2]), material);
        m.position.set((a[0] + b[0]) / 2, (a[1] + b[1]) / 2, (a[2] + b[2]) / 2);
        body.add(m);
      } else if (o.shape === "sphere") {
        const m = new THREE.Mesh(new THREE.SphereGeometry(o.radius || 0, 32, 16), material);
        m.position.set(...vec(o.center));
        body.add(m);
      } else if (o.shape === "mesh" && typeof o.mesh === "string") {
        try {
          body.add(await this.obstacleMesh(o.mesh, material));
        } catch (e) {
          problems.push(`obstacle ${i} (${o.mesh}) is not drawn: ${e.message}`);
          continue;
        }
      } else {
        problems.push(`obstacle ${i} has no shape the view knows`);
        continue;
      }
      const placed = new THREE.Group();
      placed.add(body);
      this.obstacles.add(placed);
      this.obstacleParts.push({placed, obstacle: o});
    }
    this.note = problems.join("; ");
    this.canvas.dataset.obstacles = String(this.obstacleParts.length);
    this.placeObstacles(0);
    // Said now, not only with the first frame: a job that never writes one still shows it.
    this.message.textContent = ["no surface mesh yet", this.note].filter(Boolean).join(" · ");
    this.render();
  }

  placeObstacles(t) {
    const {THREE} = this.lib;
    for (const {placed, obstacle} of this.obstacleParts || []) {
      const p = pose(THREE, obstacle.transform, obstacle.motion, t);
      placed.position.set(...p.translate);
      placed.quaternion.copy(p.rotation);
    }
  }

  async meshOf(frame) {
    const files = frame.files || {};
    const url = files["surface.obj"] || files["surface.ply"];
    if (!url) return null;
    if (this.meshCache.has(url)) return this.meshCache.get(url);
    const {THREE} = this.lib;
    const material = new THREE.MeshStandardMaterial({color: 0x3c8dde, roughness: 0.35, metalness: 0.05,
      side: THREE.DoubleSide});
    const object = await parseMesh(this.lib, await getBlob(url), material);
    // The files are written in the output frame; a z-up file turns back into the scene's y-up.
    if (this.zUp) object.rotation.x = -Math.PI / 2;
    this.meshCache.set(url, object);
    for (const [old, o] of this.meshCache) {
      if (this.meshCache.size <= MESH_CACHE) break;
      if (o === object || this.liquid.children.includes(o)) continue;
      this.meshCache.delete(old);
      o.traverse((c) => { if (c.isMesh) c.geometry.dispose(); });
    }
    return object;
  }

  /** Draws `frame` ({frame, time, files}); the latest call wins. */
  async show(frame) {
    await this.ready;
    await this.sceneDone;
    if (this.failed || !frame) return;
    this.shown = frame.frame;
    let object;
    try {
      object = await this.meshOf(frame);
    } catch (e) {
      this.message.textContent = `frame ${frame.frame}: ${e.message}`;
      return;
    }
    if (this.shown !== frame.frame) return;
    while (this.liquid.children.length) this.liquid.remove(this.liquid.children[0]);
    if (object) this.liquid.add(object);
    this.placeObstacles(frame.time || 0);
    const what = object ? `surface of frame ${frame.frame}` : `frame ${frame.frame} has no surface mesh`;
    this.message.textContent = [what, this.note].filter(Boolean).join(" · ");
    this.canvas.dataset.frame = String(frame.frame);
    this.render();
  }

  dispose() {
    this.disposed = true;
    if (this.resizeObserver) this.resizeObserver.disconnect();
    if (this.controls) this.controls.dispose();
    if (this.renderer) {
      this.renderer.dispose();
      this.renderer.forceContextLoss();
      // A frame still loading when the page was left draws nothing: rendering on the lost
      // context threw from three.js's shader compile (getShaderInfoLog is null then).
      this.renderer = null;
    }
  }
}
