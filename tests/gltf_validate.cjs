// Validate .glb files with the Khronos glTF validator; print one JSON report per file.
// Usage: node tests/gltf_validate.cjs FILE.glb...  (needs `npm install gltf-validator`)
const fs = require("fs");
const validator = require("gltf-validator");

(async () => {
  for (const path of process.argv.slice(2)) {
    const report = await validator.validateBytes(new Uint8Array(fs.readFileSync(path)), {maxIssues: 1000});
    const messages = report.issues.messages.map((m) => ({code: m.code, severity: m.severity, message: m.message}));
    console.log(JSON.stringify({path, numErrors: report.issues.numErrors, numWarnings: report.issues.numWarnings,
                                messages}));
  }
})().catch((err) => { console.error(String(err)); process.exit(1); });
