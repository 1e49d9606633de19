#!/usr/bin/env node
// Validates .glb/.gltf files with the Khronos glTF validator (npm `gltf-validator`).
// Fails (exit 1) on any error or warning; infos and hints are printed but pass.
//
//   npm install --prefix /tmp/gv gltf-validator
//   NODE_PATH=/tmp/gv/node_modules node scripts/face/validate-gltf.mjs public/face.glb
//
// NODE_PATH is honoured through createRequire, so the validator need not be a
// dependency of the repository.
import { createRequire } from "node:module";
import { readFileSync } from "node:fs";
import path from "node:path";

const require = createRequire(path.join(process.cwd(), "noop.js"));
let validator;
try {
  validator = require("gltf-validator");
} catch {
  const roots = (process.env.NODE_PATH || "").split(path.delimiter).filter(Boolean);
  for (const root of roots) {
    try {
      validator = createRequire(path.join(root, "noop.js"))("gltf-validator");
      break;
    } catch {}
  }
}
if (!validator) {
  console.error("gltf-validator not found: npm install --prefix /tmp/gv gltf-validator, then set NODE_PATH=/tmp/gv/node_modules");
  process.exit(2);
}

const files = process.argv.slice(2);
if (files.length === 0) {
  console.error("usage: validate-gltf.mjs FILE.glb...");
  process.exit(2);
}
const SEVERITY = ["error", "warning", "info", "hint"];
let failed = false;
for (const file of files) {
  const report = await validator.validateBytes(new Uint8Array(readFileSync(file)), {
    uri: file,
    maxIssues: 0,
  });
  const { numErrors, numWarnings, numInfos, numHints, messages } = report.issues;
  console.log(`${file}: ${numErrors} errors, ${numWarnings} warnings, ${numInfos} infos, ${numHints} hints`);
  for (const m of messages) {
    console.log(`  ${SEVERITY[m.severity] ?? m.severity} ${m.code} ${m.pointer ?? ""}: ${m.message}`);
  }
  if (numErrors > 0 || numWarnings > 0) failed = true;
}
process.exit(failed ? 1 : 0);
