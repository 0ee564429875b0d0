#!/usr/bin/env node
// Validates a glTF 2.0 file (.gltf or .glb) with the Khronos glTF validator
// and prints a JSON summary on stdout:
//   { file, validatorVersion, mimeType, errors, warnings, infos, hints,
//     codes: { CODE: count, ... }, messages: [ { code, severity, pointer, message } ] }
// Exit status: 0 when the report has no errors, 1 when it has, 2 on bad usage
// or when the validator could not read the file at all.
//
// Set up once with `cd tools && npm install`; then
//   node tools/validate-gltf.mjs out.glb
import { readFile } from 'node:fs/promises';
import path from 'node:path';
import validator from 'gltf-validator';

const SEVERITY = ['error', 'warning', 'info', 'hint'];

async function main() {
  const file = process.argv[2];
  if (!file || process.argv.length > 3) {
    console.error('usage: node tools/validate-gltf.mjs FILE.gltf|FILE.glb');
    return 2;
  }
  let bytes;
  try {
    bytes = new Uint8Array(await readFile(file));
  } catch (e) {
    console.error(`${file}: ${e.message}`);
    return 2;
  }
  let report;
  try {
    report = await validator.validateBytes(bytes, {
      uri: path.basename(file),
      maxIssues: 0, // report every issue
      externalResourceFunction: (uri) =>
        readFile(path.resolve(path.dirname(file), decodeURIComponent(uri))).then(
          (b) => new Uint8Array(b),
        ),
    });
  } catch (e) {
    console.error(`${file}: the validator could not read it: ${e}`);
    return 2;
  }
  const issues = report.issues;
  const codes = {};
  for (const m of issues.messages) codes[m.code] = (codes[m.code] ?? 0) + 1;
  const summary = {
    file,
    validatorVersion: report.validatorVersion,
    mimeType: report.mimeType,
    errors: issues.numErrors,
    warnings: issues.numWarnings,
    infos: issues.numInfos,
    hints: issues.numHints,
    truncated: issues.truncated,
    codes,
    messages: issues.messages.slice(0, 50).map((m) => ({
      code: m.code,
      severity: SEVERITY[m.severity] ?? m.severity,
      pointer: m.pointer ?? m.offset,
      message: m.message,
    })),
    info: report.info,
  };
  console.log(JSON.stringify(summary, null, 2));
  return issues.numErrors > 0 ? 1 : 0;
}

process.exitCode = await main();
