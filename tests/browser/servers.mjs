// Servers of a test's own: `sophie serve` started from Node with the flags
// and study file a test needs (a recruitment platform, a public URL behind
// a proxy, a binary alone in an empty folder), on a free port with a fresh
// database, stopped when the test file ends.
//
// `cargo xtask test` passes SOPHIE_SERVER_BIN (the binary it built for the
// browser tests); the server prints `listening on http://<addr>` first.
import { spawn } from "node:child_process";
import { mkdtempSync, writeFileSync, rmSync, openSync } from "node:fs";
import { tmpdir } from "node:os";
import { join } from "node:path";
import { randomBytes } from "node:crypto";
import { after } from "node:test";
import { ARTIFACTS } from "./helpers.mjs";

export const SERVER_BIN = process.env.SOPHIE_SERVER_BIN;
if (!SERVER_BIN) throw new Error("SOPHIE_SERVER_BIN must be set (run `cargo xtask test`)");

/// Starts `bin serve` in a fresh temporary folder (its working directory
/// unless `cwd` is given) with a fresh database. `study` is the text of a
/// study file (TOML), if any; `args` more flags; `name` names its log in
/// the artifacts. Resolves to { url, token, dir, stop } once it listens.
export async function startServer({ name = "server", study, args = [], bin = SERVER_BIN, cwd, env = {} } = {}) {
  const dir = mkdtempSync(join(tmpdir(), `sophie-${name}-`));
  const token = randomBytes(24).toString("hex");
  const flags = ["serve", "--addr", "127.0.0.1:0", "--db", join(dir, "study.db"), "--admin-token", token];
  if (study !== undefined) {
    const file = join(dir, "study.toml");
    writeFileSync(file, study);
    flags.push("--study", file);
  }
  flags.push(...args);
  const log = openSync(join(ARTIFACTS, `${name}.log`), "w");
  const child = spawn(bin, flags, { cwd: cwd ?? dir, env: { ...process.env, ...env }, stdio: ["ignore", "pipe", log] });
  const url = await new Promise((resolve, reject) => {
    let out = "";
    const timer = setTimeout(() => reject(new Error(`${name}: no "listening on" line in 60 s: ${out}`)), 60_000);
    child.stdout.on("data", (chunk) => {
      out += chunk;
      const found = /listening on (http:\/\/\S+)/.exec(out);
      if (found) {
        clearTimeout(timer);
        resolve(found[1]);
      }
    });
    child.on("exit", (code) => {
      clearTimeout(timer);
      reject(new Error(`${name} exited with ${code} before listening (see artifacts/${name}.log): ${out}`));
    });
  });
  child.stdout.resume();
  let stopped = false;
  const stop = async () => {
    if (stopped) return;
    stopped = true;
    if (child.exitCode === null) {
      const exited = new Promise((resolve) => child.once("exit", resolve));
      child.kill("SIGTERM");
      await exited;
    }
    rmSync(dir, { recursive: true, force: true });
  };
  running.push(stop);
  return { url, token, dir, stop, child };
}

// Every server a test file started is stopped when the file ends. Registered
// once, here, at the file's top level: `after` called inside a `before`
// hook would run as soon as that hook ends.
const running = [];
after(() => Promise.all(running.splice(0).map((stop) => stop())));
