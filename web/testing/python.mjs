// Ask the reference decoder (codec/, through testing/pyfix.py and the project's .venv).
import { execFileSync } from 'node:child_process';
import { existsSync } from 'node:fs';
import path from 'node:path';
import { fileURLToPath } from 'node:url';

export const ROOT = path.resolve(path.dirname(fileURLToPath(import.meta.url)), '..', '..');
export const PYTHON = path.join(ROOT, '.venv', 'bin', 'python');
const PYFIX = path.join(ROOT, 'web', 'testing', 'pyfix.py');

function python() {
  if (!existsSync(PYTHON)) throw new Error(`${PYTHON} is missing: run tools/test.sh once to create the venv`);
  return PYTHON;
}

/** Answers of codec.decode for [{file, prefixes, raw, mesh}]: one object per (file, k). */
export function pythonDecode(requests) {
  const out = execFileSync(python(), [PYFIX, 'decode'], {
    input: JSON.stringify(requests), maxBuffer: 1 << 30, encoding: 'utf8',
  });
  return out.trim().split('\n').filter(Boolean).map((line) => JSON.parse(line));
}

/** Write the demo/benchmark inputs (camera, 2048x2048) into `dir`. */
export function pythonAssets(dir) {
  return execFileSync(python(), [PYFIX, 'assets', dir], { encoding: 'utf8' });
}
