import { defineConfig } from 'vite';

// The page is served by `twinarm ui` from dist/ (relative asset paths).
export default defineConfig({
  base: './',
  build: { outDir: 'dist', emptyOutDir: true, chunkSizeWarningLimit: 1024 },
});
