import { defineConfig } from "vite";

// `npm run dev` proxies the API to a server started with `make run` (or ML_SERVER=http://host:port).
const server = process.env.ML_SERVER ?? "http://127.0.0.1:8000";

export default defineConfig({
  base: "./",
  build: { outDir: "dist", emptyOutDir: true, chunkSizeWarningLimit: 1500 },
  server: {
    proxy: {
      "/api": { target: server, ws: true },
      "/files": { target: server },
    },
  },
});
