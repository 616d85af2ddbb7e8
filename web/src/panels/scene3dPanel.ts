// `scene3d`: the scene in 3D (three.js, orbit with the mouse) with the frame's VPLs as points sized
// and coloured by their power (and their normals, where there are few), its recorded paths as
// segments coloured by kind, and the punctual lights as markers. It opens at the scene's camera,
// pulled back so that the camera's view is inside the picture.
import * as THREE from "three";
import { GLTFLoader } from "three/examples/jsm/loaders/GLTFLoader.js";
import { OrbitControls } from "three/examples/jsm/controls/OrbitControls.js";
import type { TableBufferData } from "../types";
import { el, formatNumber } from "../util/dom";
import { PanelBase, type PanelContext } from "./panel";
import { SEGMENT_COLORS } from "./pathsPanel";
import { sourceNote } from "./sourceImage";
import { maxOf, weights } from "./tableColumns";
import { webglAvailable } from "./webgl";

const MAX_POINTS = 20000;
const MAX_NORMALS = 1024;

const POINT_VERTEX = `
attribute float size;
attribute vec3 vplColor;
uniform float scale;
varying vec3 vColor;
void main() {
  vColor = vplColor;
  vec4 view = modelViewMatrix * vec4(position, 1.0);
  gl_PointSize = max(2.0, size * scale / -view.z);
  gl_Position = projectionMatrix * view;
}`;

const POINT_FRAGMENT = `
varying vec3 vColor;
void main() {
  vec2 d = gl_PointCoord - 0.5;
  float r = dot(d, d);
  if (r > 0.25) discard;
  gl_FragColor = vec4(vColor * (r > 0.16 ? 0.35 : 1.0), 1.0);
}`;

export class Scene3DPanel extends PanelBase {
  private readonly host = el("div", { class: "scene3d-host" });
  private readonly caption = el("div", { class: "buffer-caption" });
  private renderer: THREE.WebGLRenderer | null = null;
  private readonly scene = new THREE.Scene();
  private readonly camera = new THREE.PerspectiveCamera(45, 1, 0.01, 100);
  private controls: OrbitControls | null = null;
  private readonly overlays = new THREE.Group();
  private extent = 1;
  private loaded = false;
  private shownKey = "";
  private readonly pointMaterial = new THREE.ShaderMaterial({
    uniforms: { scale: { value: 1 } },
    vertexShader: POINT_VERTEX,
    fragmentShader: POINT_FRAGMENT,
  });
  private readonly observer: ResizeObserver;

  constructor(ctx: PanelContext) {
    super(ctx, "scene3d-panel");
    this.element.append(this.host, this.caption);
    this.observer = new ResizeObserver(() => this.fit());
    this.observer.observe(this.host);
    if (!webglAvailable()) {
      this.caption.textContent = "the 3D view needs WebGL, which this browser does not offer";
      return;
    }
    this.renderer = new THREE.WebGLRenderer({ antialias: true });
    this.renderer.setPixelRatio(window.devicePixelRatio || 1);
    this.renderer.setClearColor(0x15171c);
    this.host.append(this.renderer.domElement);
    this.controls = new OrbitControls(this.camera, this.renderer.domElement);
    this.controls.addEventListener("change", () => this.paint());
    this.scene.add(new THREE.HemisphereLight(0xffffff, 0x444450, 1.6), this.overlays);
    const head = new THREE.DirectionalLight(0xffffff, 1.2);
    this.camera.add(head);
    this.scene.add(this.camera);
    void this.load();
  }

  private async load(): Promise<void> {
    try {
      const gltf = await new GLTFLoader().loadAsync(this.ctx.sceneUrl);
      const root = gltf.scene;
      root.updateMatrixWorld(true);
      const lights: THREE.Light[] = [];
      root.traverse((object) => {
        if (object instanceof THREE.Light) lights.push(object);
        if (object instanceof THREE.Mesh) {
          const source = object.material as THREE.MeshStandardMaterial;
          object.material = new THREE.MeshLambertMaterial({
            color: source.color ?? new THREE.Color(0.8, 0.8, 0.8),
            map: source.map ?? null,
            emissive: source.emissive && source.emissive.getHex() ? new THREE.Color(1, 0.95, 0.8) : new THREE.Color(0),
            side: THREE.DoubleSide,
          });
        }
      });
      // the scene's lights become markers: their glTF intensities mean nothing to this preview
      for (const light of lights) {
        const marker = new THREE.Mesh(
          new THREE.OctahedronGeometry(1),
          new THREE.MeshBasicMaterial({ color: 0xffd166, wireframe: true }),
        );
        light.getWorldPosition(marker.position);
        marker.userData.light = true;
        light.parent?.remove(light);
        this.scene.add(marker);
      }
      this.scene.add(root);
      const box = new THREE.Box3().setFromObject(root);
      const size = box.getSize(new THREE.Vector3());
      const center = box.getCenter(new THREE.Vector3());
      this.extent = Math.max(size.x, size.y, size.z) || 1;
      this.scene.traverse((o) => o.userData.light && o.scale.setScalar(this.extent * 0.015));
      this.camera.near = this.extent * 0.002;
      this.camera.far = this.extent * 50;
      this.placeCamera(gltf.cameras[0], center);
      this.loaded = true;
      this.shownKey = "";
      this.schedule();
    } catch (error) {
      this.caption.textContent = `the scene could not be loaded (${String(error)})`;
    }
  }

  private placeCamera(sceneCamera: THREE.Camera | undefined, center: THREE.Vector3): void {
    if (sceneCamera instanceof THREE.PerspectiveCamera) {
      sceneCamera.updateMatrixWorld(true);
      const eye = sceneCamera.getWorldPosition(new THREE.Vector3());
      const forward = sceneCamera.getWorldDirection(new THREE.Vector3());
      const distance = Math.max(this.extent * 0.5, forward.dot(center.clone().sub(eye)));
      const target = eye.clone().addScaledVector(forward, distance);
      this.camera.fov = sceneCamera.fov;
      this.camera.position.copy(eye).addScaledVector(forward, -distance * 0.2);
      this.camera.up.copy(sceneCamera.up.clone().applyQuaternion(sceneCamera.getWorldQuaternion(new THREE.Quaternion())));
      this.controls?.target.copy(target);
    } else {
      this.camera.position.copy(center).add(new THREE.Vector3(0, this.extent * 0.3, this.extent * 1.6));
      this.controls?.target.copy(center);
    }
    this.controls?.update();
  }

  protected draw(): void {
    if (!this.renderer || !this.loaded) {
      this.setReady(false, this.caption.textContent ?? "loading the scene…");
      return;
    }
    const source = this.ctx.renders.main;
    const frame = source.frame;
    const key = `${source.generation}:${frame?.index ?? -1}`;
    if (key !== this.shownKey) {
      this.shownKey = key;
      this.clearOverlays();
      const vpls = frame?.buffers.get("vpls");
      const paths = frame?.buffers.get("paths");
      const parts: string[] = [];
      if (vpls?.type === "table") {
        this.addVpls(vpls);
        parts.push(`${formatNumber(vpls.rows)} VPLs`);
      }
      if (paths?.type === "table") {
        this.addPaths(paths);
        parts.push(`${formatNumber(paths.rows)} path segments`);
      }
      const note = sourceNote(source);
      this.caption.textContent = `${parts.join(" · ") || note?.text || "the scene"} · drag to orbit, scroll to zoom`;
      this.element.dataset.vpls = String(vpls?.type === "table" ? vpls.rows : 0);
    }
    this.paint();
    this.setReady(true);
  }

  private clearOverlays(): void {
    for (const child of [...this.overlays.children]) {
      if (child instanceof THREE.Points || child instanceof THREE.LineSegments) child.geometry.dispose();
      this.overlays.remove(child);
    }
  }

  private addVpls(t: TableBufferData): void {
    const c = t.columns;
    const power = weights(t) ?? new Float32Array(t.rows).fill(1);
    const max = maxOf(power) || 1;
    const stride = Math.max(1, Math.ceil(t.rows / MAX_POINTS));
    const n = Math.ceil(t.rows / stride);
    const positions = new Float32Array(n * 3);
    const colors = new Float32Array(n * 3);
    const sizes = new Float32Array(n);
    for (let k = 0, i = 0; i < t.rows; i += stride, k++) {
      // lifted off the surface along the normal, or the wall would hide half of each point
      const lift = this.extent * 0.01;
      positions.set([c.x[i] + (c.nx?.[i] ?? 0) * lift, c.y[i] + (c.ny?.[i] ?? 0) * lift, c.z[i] + (c.nz?.[i] ?? 0) * lift], k * 3);
      const rgb = [c.r?.[i] ?? 1, c.g?.[i] ?? 1, c.b?.[i] ?? 1];
      const top = Math.max(...rgb, 1e-12);
      const brightness = 0.35 + 0.65 * Math.pow(Math.max(0, power[i]) / max, 0.25);
      colors.set(rgb.map((v) => (Math.max(0, v) / top) * brightness), k * 3);
      sizes[k] = this.extent * 0.07 * (0.3 + 0.7 * Math.cbrt(Math.max(0, power[i]) / max));
    }
    const geometry = new THREE.BufferGeometry();
    geometry.setAttribute("position", new THREE.BufferAttribute(positions, 3));
    geometry.setAttribute("vplColor", new THREE.BufferAttribute(colors, 3));
    geometry.setAttribute("size", new THREE.BufferAttribute(sizes, 1));
    this.overlays.add(new THREE.Points(geometry, this.pointMaterial));
    if (t.rows <= MAX_NORMALS && c.nx && c.ny && c.nz) {
      const length = this.extent * 0.04;
      const ends = new Float32Array(t.rows * 6);
      for (let i = 0; i < t.rows; i++) {
        ends.set([c.x[i], c.y[i], c.z[i], c.x[i] + c.nx[i] * length, c.y[i] + c.ny[i] * length, c.z[i] + c.nz[i] * length], i * 6);
      }
      const lines = new THREE.BufferGeometry();
      lines.setAttribute("position", new THREE.BufferAttribute(ends, 3));
      this.overlays.add(new THREE.LineSegments(lines, new THREE.LineBasicMaterial({ color: 0x9fb4d0 })));
    }
  }

  private addPaths(t: TableBufferData): void {
    const c = t.columns;
    const ends = new Float32Array(t.rows * 6);
    const colors = new Float32Array(t.rows * 6);
    for (let i = 0; i < t.rows; i++) {
      ends.set([c.x0[i], c.y0[i], c.z0[i], c.x1[i], c.y1[i], c.z1[i]], i * 6);
      const color = new THREE.Color(SEGMENT_COLORS[c.kind[i]] ?? "#999999");
      colors.set([color.r, color.g, color.b, color.r, color.g, color.b], i * 6);
    }
    const geometry = new THREE.BufferGeometry();
    geometry.setAttribute("position", new THREE.BufferAttribute(ends, 3));
    geometry.setAttribute("color", new THREE.BufferAttribute(colors, 3));
    this.overlays.add(new THREE.LineSegments(geometry, new THREE.LineBasicMaterial({ vertexColors: true })));
  }

  private fit(): void {
    if (!this.renderer) return;
    const rect = this.host.getBoundingClientRect();
    if (rect.width < 2 || rect.height < 2) return;
    this.renderer.setSize(rect.width, rect.height, false);
    this.camera.aspect = rect.width / rect.height;
    this.camera.updateProjectionMatrix();
    this.paint();
  }

  private paint(): void {
    if (!this.renderer) return;
    const height = this.renderer.domElement.height;
    this.pointMaterial.uniforms.scale.value = height / (2 * Math.tan((this.camera.fov * Math.PI) / 360));
    this.renderer.render(this.scene, this.camera);
  }

  resize(): void {
    this.fit();
  }

  dispose(): void {
    this.observer.disconnect();
    this.controls?.dispose();
    this.renderer?.dispose();
    this.renderer?.forceContextLoss();
    super.dispose();
  }
}
