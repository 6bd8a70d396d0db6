// Validates glTF/GLB files with the Khronos glTF-Validator (npm `gltf-validator`).
//
//   node scenes/validate.mjs [--validator-dir DIR] [FILE ...]
//
// Without FILEs: every *.gltf and *.glb next to this script. DIR is the folder holding
// `node_modules/gltf-validator` (default: $GLTF_VALIDATOR_DIR, else normal resolution).
// Prints every issue (errors, warnings, infos, hints) per file and a summary; exits 1
// when any file has an error or cannot be read/parsed, 2 on bad usage.
import { createRequire } from "node:module";
import { readFileSync, readdirSync } from "node:fs";
import path from "node:path";
import { fileURLToPath } from "node:url";

const here = path.dirname(fileURLToPath(import.meta.url));
const args = process.argv.slice(2);
let validatorDir = process.env.GLTF_VALIDATOR_DIR || "";
const files = [];
for (let i = 0; i < args.length; i++) {
  if (args[i] === "--validator-dir") {
    validatorDir = args[++i];
    if (!validatorDir) {
      console.error("--validator-dir needs a folder");
      process.exit(2);
    }
  } else {
    files.push(path.resolve(args[i]));
  }
}
if (files.length === 0) {
  for (const f of readdirSync(here).sort()) {
    if (f.endsWith(".gltf") || f.endsWith(".glb")) files.push(path.join(here, f));
  }
}

const require = createRequire(validatorDir ? path.join(path.resolve(validatorDir), "node_modules", "x.js") : import.meta.url);
const validator = require("gltf-validator");
const SEVERITY = ["error", "warning", "info", "hint"];

let failed = 0;
const totals = [0, 0, 0, 0];
console.log(`glTF-Validator ${validator.version()}`);
for (const file of files) {
  const dir = path.dirname(file);
  let report;
  try {
    report = await validator.validateBytes(new Uint8Array(readFileSync(file)), {
      uri: path.basename(file),
      maxIssues: 0, // unlimited
      writeTimestamp: false,
      // External buffers/images relative to the file; refuse paths leaving its folder.
      externalResourceFunction: (uri) => {
        const p = path.resolve(dir, decodeURIComponent(uri));
        if (path.relative(dir, p).startsWith("..")) return Promise.reject(`outside ${dir}: ${uri}`);
        try {
          return Promise.resolve(new Uint8Array(readFileSync(p)));
        } catch (e) {
          return Promise.reject(String(e));
        }
      },
    });
  } catch (e) {
    console.log(`FAIL ${path.basename(file)}: validator could not read it: ${e}`);
    failed++;
    continue;
  }
  const is = report.issues;
  const counts = [is.numErrors, is.numWarnings, is.numInfos, is.numHints];
  counts.forEach((c, i) => (totals[i] += c));
  const status = is.numErrors > 0 ? "FAIL" : "ok  ";
  if (is.numErrors > 0) failed++;
  console.log(`${status} ${path.basename(file)}: ${counts[0]} errors, ${counts[1]} warnings, ${counts[2]} infos, ${counts[3]} hints` +
    ` (${report.info?.totalTriangleCount ?? "?"} triangles drawn)`);
  for (const m of is.messages) {
    console.log(`       ${SEVERITY[m.severity]} ${m.code} at ${m.pointer ?? m.offset ?? "-"}: ${m.message}`);
  }
}
console.log(`${files.length} files, ${failed} failing; totals: ${totals[0]} errors, ${totals[1]} warnings, ${totals[2]} infos, ${totals[3]} hints`);
process.exit(failed > 0 || files.length === 0 ? 1 : 0);
