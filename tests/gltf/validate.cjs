// Validates a glTF/GLB file with the Khronos glTF validator (npm gltf-validator): prints the issues and exits 0
// only when there are no errors and no warnings.
// usage: node validate.cjs NODE_MODULES FILE.glb
'use strict';
const fs = require('node:fs');
const path = require('node:path');
const validator = require(path.resolve(process.argv[2], 'gltf-validator'));
const file = process.argv[3];
validator
  .validateBytes(new Uint8Array(fs.readFileSync(file)), { maxIssues: 100, uri: path.basename(file) })
  .then((report) => {
    const issues = report.issues;
    for (const m of issues.messages) console.log(`${m.severity === 0 ? 'error' : m.severity === 1 ? 'warning' : 'info'}: ${m.code} ${m.pointer || ''}: ${m.message}`);
    console.log(`errors ${issues.numErrors}, warnings ${issues.numWarnings}, infos ${issues.numInfos}, hints ${issues.numHints}`);
    process.exit(issues.numErrors + issues.numWarnings === 0 ? 0 : 1);
  })
  .catch((error) => {
    console.log(`validator failed: ${error}`);
    process.exit(2);
  });
