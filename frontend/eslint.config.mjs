// eslint over the app's own modules (not vendor/ or node_modules/): the recommended rules,
// browser globals, ES modules. `npm run lint`; tests/test_frontend.py runs it.
import js from "@eslint/js";
import globals from "globals";

export default [
  { ignores: ["vendor/**", "node_modules/**"] },
  js.configs.recommended,
  {
    files: ["**/*.js"],
    languageOptions: { ecmaVersion: 2023, sourceType: "module", globals: globals.browser },
  },
  { files: ["**/*.mjs"], languageOptions: { globals: globals.node } },
];
