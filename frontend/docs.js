/* global SwaggerUIBundle -- from vendor/swagger-ui/swagger-ui-bundle.js, loaded before this module */
// /docs: Swagger UI over the app's own /openapi.json. A file, not an inline script: the
// Content-Security-Policy runs scripts of this origin only. "Try it out" sends the session
// cookie; writes also need the CSRF header, which this adds from its cookie. A module (run
// after the classic bundle script above it), so it shares the API client's csrfToken.
import { csrfToken } from "/api.js";

window.ui = SwaggerUIBundle({
  url: "/openapi.json",
  dom_id: "#swagger-ui",
  deepLinking: true,
  requestInterceptor: (req) => {
    const token = csrfToken();
    if (token) req.headers["X-CSRF-Token"] = token;
    return req;
  },
});
