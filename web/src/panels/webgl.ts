// Whether this browser can make a WebGL 2 context, asked once without three.js (which would log an
// error where it cannot).
let available: boolean | null = null;

export function webglAvailable(): boolean {
  if (available === null) {
    try {
      const canvas = document.createElement("canvas");
      const gl = canvas.getContext("webgl2");
      available = gl !== null;
      gl?.getExtension("WEBGL_lose_context")?.loseContext();
    } catch {
      available = false;
    }
  }
  return available;
}
