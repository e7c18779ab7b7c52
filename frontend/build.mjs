// The frontend's build: copy the pinned libraries from node_modules into vendor/, which the
// backend serves with the rest of this folder. The app itself is plain ES modules, unbundled.
import { copyFileSync, mkdirSync } from "node:fs";

const files = [
  ["node_modules/uplot/dist/uPlot.esm.js", "vendor/uPlot.esm.js"],
  ["node_modules/uplot/dist/uPlot.min.css", "vendor/uPlot.min.css"],
  // /docs: Swagger UI served by the app itself (the CSP allows no CDN)
  ["node_modules/swagger-ui-dist/swagger-ui-bundle.js", "vendor/swagger-ui/swagger-ui-bundle.js"],
  ["node_modules/swagger-ui-dist/swagger-ui.css", "vendor/swagger-ui/swagger-ui.css"],
  // the browser tests' accessibility check (tests/browser/test_a11y.py injects it)
  ["node_modules/axe-core/axe.min.js", "vendor/axe.min.js"],
];
mkdirSync("vendor/swagger-ui", { recursive: true });
for (const [from, to] of files) copyFileSync(from, to);
console.log(`frontend: ${files.length} files in vendor/`);
