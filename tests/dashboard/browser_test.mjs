// The dashboard in a real browser (Debian's chromium, headless, driven by
// playwright-core from host_sim/web/node_modules), against the virtual rig or
// the emulator image under QEMU. Every server and the browser are started on
// ephemeral ports and killed at the end, whatever happens.
//
//   node browser_test.mjs rig  --sim EXE --link EXE --scenario TOML --web DIR --out DIR [--chromium PATH]
//   node browser_test.mjs qemu --link EXE --qemu EXE --elf ELF --web DIR --out DIR [--chromium PATH]
//
// rig: the page loads with the token and shows every parameter row; a value
// set in the page reads back through `ballwheel-link params get`; the board's
// refusals (an arm outside the window, unstable gains) show its reason; after
// start the drawing's pixels change and the scope gets >= 990 samples/s for
// 5 s; a tap moves the ball and the loop brings it back; a second page sees
// the same board; record and replay; closing the page while armed leaves the
// board balancing (its link-loss rule); requests without the token, with a
// foreign Origin or a foreign Host are refused. The figures of
// docs/dashboard.md (latency tick -> page, frame rate, the page's CPU) are
// written to OUT/dashboard-numbers.json with a screenshot, OUT/dashboard.png.
// qemu: the same page against the emulator image: it loads, shows the board's
// Hello and every parameter row, its telemetry arrives, and the arm refusal
// on QEMU's synthetic sensor is shown with the board's reason.
import { spawn, spawnSync } from "node:child_process";
import { createRequire } from "node:module";
import fs from "node:fs";
import http from "node:http";
import net from "node:net";
import os from "node:os";
import path from "node:path";

const argv = process.argv.slice(2);
const mode = argv[0];
const opt = (name, fallback) => {
  const i = argv.indexOf(`--${name}`);
  return i >= 0 ? argv[i + 1] : fallback;
};
const out = opt("out");
const web = path.resolve(opt("web"));
const chromiumPath = opt("chromium", "/usr/bin/chromium");
fs.mkdirSync(out, { recursive: true });

const failures = [];
let checks = 0;
function check(cond, what) {
  checks++;
  console.log(`${cond ? "ok  " : "FAIL"}  ${what}`);
  if (!cond) failures.push(what);
  return cond;
}
const sleep = (ms) => new Promise((r) => setTimeout(r, ms));

// ---------------------------------------------------------------- processes
const children = [];
function start(cmd, args, name) {
  const p = spawn(cmd, args, { stdio: ["ignore", "pipe", "pipe"] });
  p.lines = [];
  p.name = name;
  let buf = "";
  const take = (d) => {
    buf += d.toString();
    let nl;
    while ((nl = buf.indexOf("\n")) >= 0) {
      const line = buf.slice(0, nl);
      buf = buf.slice(nl + 1);
      p.lines.push(line);
      if (process.env.BALLWHEEL_TEST_VERBOSE) console.log(`[${name}] ${line}`);
    }
  };
  p.stdout.on("data", take);
  p.stderr.on("data", take);
  children.push(p);
  return p;
}
async function waitLine(p, prefix, ms) {
  const end = Date.now() + ms;
  while (Date.now() < end) {
    const l = p.lines.find((x) => x.startsWith(prefix));
    if (l) return l.slice(prefix.length).trim();
    if (p.exitCode !== null) break;
    await sleep(50);
  }
  throw new Error(`${p.name}: no "${prefix}" within ${ms} ms; it said: ${p.lines.slice(-5).join(" | ")}`);
}
function stop(p) {
  return new Promise((resolve) => {
    if (!p || p.exitCode !== null || p.signalCode !== null) return resolve();
    p.once("exit", () => resolve());
    p.kill("SIGTERM");
    setTimeout(() => { if (p.exitCode === null) p.kill("SIGKILL"); }, 3000);
  });
}
function run(cmd, args, ms = 30000) {
  const r = spawnSync(cmd, args, { encoding: "utf8", timeout: ms });
  return { code: r.status, out: r.stdout || "", err: r.stderr || "" };
}
function freePort() {
  return new Promise((resolve) => {
    const s = net.createServer();
    s.listen(0, "127.0.0.1", () => { const { port } = s.address(); s.close(() => resolve(port)); });
  });
}

/// CPU seconds (user + system) of this process's descendants but `except`
/// (chromium's processes: the browser, the renderer, the compositor).
function cpuSeconds(except) {
  const tick = 100;  // USER_HZ
  const procs = new Map();
  for (const d of fs.readdirSync("/proc")) {
    if (!/^\d+$/.test(d)) continue;
    try {
      const st = fs.readFileSync(`/proc/${d}/stat`, "utf8");
      const f = st.slice(st.lastIndexOf(")") + 2).split(" ");
      procs.set(Number(d), { ppid: Number(f[1]), cpu: (Number(f[11]) + Number(f[12])) / tick });
    } catch { /* gone */ }
  }
  const mine = new Set([process.pid]);
  let grew = true;
  while (grew) {
    grew = false;
    for (const [pid, p] of procs) if (!mine.has(pid) && mine.has(p.ppid) && !except.includes(pid)) { mine.add(pid); grew = true; }
  }
  let sum = 0;
  for (const pid of mine) if (pid !== process.pid) sum += procs.get(pid).cpu;
  return sum;
}

// ---------------------------------------------------------------- raw HTTP
/// A GET with exactly these headers (a browser would not let us forge Host).
function rawGet(port, target, headers, upgrade = false) {
  return new Promise((resolve) => {
    const h = { ...headers };
    if (upgrade) Object.assign(h, { Connection: "Upgrade", Upgrade: "websocket", "Sec-WebSocket-Version": "13",
                                    "Sec-WebSocket-Key": "dGhlIHNhbXBsZSBub25jZQ==" });
    const req = http.request({ host: "127.0.0.1", port, path: target, method: "GET", headers: h, setHost: false });
    req.on("response", (res) => { res.resume(); resolve(res.statusCode); });
    req.on("upgrade", (res, socket) => { socket.destroy(); resolve(res.statusCode); });
    req.on("error", () => resolve(-1));
    req.setTimeout(5000, () => { req.destroy(); resolve(-2); });
    req.end();
  });
}
async function checkRefusals(port, token) {
  const host = `127.0.0.1:${port}`;
  const good = `/?token=${token}`;
  check(await rawGet(port, good, { Host: host }) === 200, "HTTP: the page with its token and Host is served (200)");
  check(await rawGet(port, "/", { Host: host }) === 403, "HTTP: without the token: 403");
  check(await rawGet(port, "/?token=0123456789abcdef0123456789abcdef", { Host: host }) === 403, "HTTP: a wrong token: 403");
  check(await rawGet(port, "/app.js", { Host: host }) === 403, "HTTP: a script without the token: 403");
  check(await rawGet(port, good, { Host: `evil.example:${port}` }) === 403, "HTTP: a foreign Host (DNS rebinding): 403");
  check(await rawGet(port, good, { Host: host, Origin: "http://evil.example" }) === 403, "HTTP: a foreign Origin: 403");
  check(await rawGet(port, `/ws?token=${token}`, { Host: host, Origin: `http://${host}` }, true) === 101,
        "WebSocket: with the token and its own Origin: 101 (switching protocols)");
  check(await rawGet(port, "/ws", { Host: host, Origin: `http://${host}` }, true) === 403, "WebSocket: without the token: 403");
  check(await rawGet(port, `/ws?token=${token}`, { Host: host, Origin: "http://evil.example" }, true) === 403,
        "WebSocket: a foreign Origin: 403");
  check(await rawGet(port, `/ws?token=${token}`, { Host: `evil.example:${port}`, Origin: `http://evil.example:${port}` }, true) === 403,
        "WebSocket: a foreign Host: 403");
  check(await rawGet(port, `/files/..%2f..%2fetc/passwd.csv?token=${token}`, { Host: host }) === 404,
        "HTTP: a path outside the results: 404");
}

// ---------------------------------------------------------------- the browser
const require = createRequire(path.join(web, "package.json"));
let chromium;
try {
  ({ chromium } = require("playwright-core"));
} catch (e) {
  console.error(`playwright-core is missing (${e.message}): run cmake/setup-debian.sh (npm ci in host_sim/web)`);
  process.exit(1);
}

let browser = null;
async function openBrowser() {
  browser = await chromium.launch({
    executablePath: chromiumPath, headless: true,
    args: ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run", "--disable-background-networking",
           "--disable-component-update", "--disable-sync", "--disable-dev-shm-usage"],
  });
  return browser;
}
async function openPage(url) {
  const page = await browser.newPage({ viewport: { width: 1400, height: 1000 } });
  page.on("pageerror", (e) => failures.push(`page error: ${e.message}`));
  await page.goto(url);
  return page;
}
const wheelPixels = (page) => page.evaluate(() => document.getElementById("wheel").toDataURL());
async function until(page, fn, arg, ms, what) {
  try {
    await page.waitForFunction(fn, arg, { timeout: ms, polling: 50 });
    return true;
  } catch {
    return check(false, `${what} (within ${ms} ms)`);
  }
}
const lastReply = (page) => page.evaluate(() => window.dash.replies[window.dash.replies.length - 1] || null);
async function clickAndReply(page, selector) {
  const n = await page.evaluate(() => window.dash.replies.length);
  await page.click(selector);
  await until(page, (k) => window.dash.replies.length > k, n, 5000, `an answer to ${selector}`);
  return lastReply(page);
}
async function setParam(page, name, value) {
  await page.fill(`[aria-label="${name}"]`, String(value));
  await page.dispatchEvent(`[aria-label="${name}"]`, "change");
  return clickAndReply(page, "#apply");
}
const percentile = (xs, p) => { const s = [...xs].sort((a, b) => a - b); return s[Math.min(s.length - 1, Math.floor(p * s.length))]; };

// ---------------------------------------------------------------- rig
async function rigTest() {
  const sim = opt("sim"), link = opt("link"), scenario = opt("scenario");
  const results = path.join(out, "results");
  fs.rmSync(results, { recursive: true, force: true });
  fs.mkdirSync(results, { recursive: true });
  // A simulation to replay beside the recording.
  const s = run(sim, ["run", scenario, "--set", "run.duration_s=3", "--set", "initial.theta2_rad=0", "--out",
                      path.join(results, "sim-paper"), "--no-plots", "--quiet"]);
  check(s.code === 0, `ballwheel-sim run for the replay (${s.err.trim()})`);

  const rig = start(sim, ["rig", scenario, "--set", "initial.theta1_rad=0.3", "--set", "initial.theta2_rad=0",
                          "--set", "sensors.ball_noise_std_rad=5e-4", "--listen", "127.0.0.1:0", "--max-seconds", "150"], "rig");
  const port = await waitLine(rig, "rig: listening on ", 15000);
  const list = run(link, ["params", "list", "--port", port]);
  check(list.code === 0, "ballwheel-link params list against the rig");
  const names = list.out.split("\n").filter((l) => /^\s*\d+\s+\S+\s+=/.test(l)).map((l) => l.trim().split(/\s+/)[1]);

  const dash = start(link, ["dashboard", "--port", port, "--http", "127.0.0.1:0", "--results", results, "--web", path.join(web, "page"),
                            "--uplot", path.join(web, "node_modules", "uplot", "dist")], "dashboard");
  const url = await waitLine(dash, "dashboard: open ", 15000);
  const u = new URL(url);
  const token = u.searchParams.get("token");
  check(/^[0-9a-f]{32}$/.test(token || ""), "the printed URL carries a random 128-bit token");
  check(u.hostname === "127.0.0.1", "the dashboard listens on 127.0.0.1 by default");
  await checkRefusals(Number(u.port), token);

  await openBrowser();
  const page = await openPage(url);
  check(await page.title() === "Ball and wheel: dashboard", "the page loads with the token");
  await until(page, () => window.dash.params.length > 0 && window.dash.stats.samples > 100, null, 10000, "parameters and telemetry arrive");
  const rows = await page.evaluate(() => window.dash.params.map((p) => p.name));
  check(names.length > 20 && JSON.stringify(rows) === JSON.stringify(names),
        `every parameter row of the board (${rows.length} of ${names.length}, in the board's order)`);
  const shown = await page.$$eval("#params tbody tr[data-name]", (trs) => trs.length);
  check(shown === names.length, `the table shows every row (${shown})`);
  check(await page.isVisible("#virtual"), "the rig's own actions are offered (the board is the virtual rig)");

  // The board's refusals, with its reason.
  let r = await clickAndReply(page, "button.primary[data-command=start]");
  check(!r.ok && /outside the arming window/.test(r.text), `start with the ball at 0.3 rad: the board's reason (${r.text})`);
  check(/outside the arming window/.test(await page.textContent("#message")), "the page shows the reason");
  r = await setParam(page, "controller.k4", 0.001);
  check(!r.ok && /unstable gains/.test(r.text), `K4 = 0.001: refused with the board's reason (${r.text})`);
  check(await page.isVisible("tr.refused"), "the refused row is marked, its reason under it");
  await page.click("#revert");
  r = await setParam(page, "controller.saturation_v", 25);
  check(!r.ok && /above the maximum/.test(r.text) && r.bound === 20, `saturation 25 V: refused with the bound (${r.text})`);
  await page.click("#revert");
  r = await setParam(page, "controller.saturation_v", 15);
  check(r.ok, `saturation 15 V set in the page (${r.text})`);

  // Start: the ball placed inside the window, then the experiment.
  await page.fill("#place-theta1", "0.05");
  r = await clickAndReply(page, "#place");
  check(r.ok, `the hand places the ball at 0.05 rad (${r.text})`);
  await sleep(100);
  r = await clickAndReply(page, "button.primary[data-command=start]");
  check(r.ok && /armed/.test(r.text), `start: armed (${r.text})`);
  await until(page, () => window.dash.mode === 1, null, 3000, "the page shows balancing");
  check(await page.isVisible("#armed"), "the armed banner says what closing the page does");
  const px0 = await wheelPixels(page);
  await sleep(150);
  const px1 = await wheelPixels(page);
  check(px0 !== px1, "after start the drawing's pixels change");

  // 5 s at 1 kHz: samples, latency, frames, the page's CPU.
  const cdp = await page.context().newCDPSession(page);
  await cdp.send("Performance.enable");
  const metric = async () => Object.fromEntries((await cdp.send("Performance.getMetrics")).metrics.map((m) => [m.name, m.value]));
  const m0 = await metric();
  const cpu0 = cpuSeconds([rig.pid, dash.pid]);
  const s0 = await page.evaluate(() => ({ n: window.dash.stats.samples, f: window.dash.stats.frames, t: performance.now(), l: window.dash.stats.latencies.length }));
  await sleep(5000);
  const m1 = await metric();
  const cpu1 = cpuSeconds([rig.pid, dash.pid]);
  const s1 = await page.evaluate(() => ({ n: window.dash.stats.samples, f: window.dash.stats.frames, t: performance.now(), l: window.dash.stats.latencies.length }));
  const secs = (s1.t - s0.t) / 1000;
  // The batches that arrived in the window: samples per second of the page's
  // clock between the first and the last, and ticks the board sent that never came.
  const arr = await page.evaluate(([a, b]) => window.dash.stats.arrivals.filter((x) => x[0] >= a && x[0] <= b), [s0.t, s1.t]);
  const first = arr[0], last = arr[arr.length - 1];
  const pageRate = (last[1] - first[1]) / ((last[0] - first[0]) / 1000);
  const rate = (last[1] - first[1]) / ((last[3] - first[3]) / 1000);  // per second of the host's clock
  const lost = (last[2] - first[2]) - (last[1] - first[1]);
  const lat = await page.evaluate(([a, b]) => window.dash.stats.latencies.slice(a, b), [s0.l, s1.l]);
  const numbers = {
    samples_per_s: rate,
    samples_per_s_page_clock: pageRate,
    ticks_lost: lost,
    latency_ms: { median: percentile(lat, 0.5), p99: percentile(lat, 0.99), max: Math.max(...lat), n: lat.length },
    fps: (s1.f - s0.f) / secs,
    chromium_cpu_cores: (cpu1 - cpu0) / secs,
    page_main_thread_busy_fraction: (m1.TaskDuration - m0.TaskDuration) / secs,
    page_script_fraction: (m1.ScriptDuration - m0.ScriptDuration) / secs,
    measured_s: secs,
    load_average: os.loadavg(),
    cpus: os.cpus().length,
    chromium: browser.version(),
    date: new Date().toISOString(),
  };
  // Every tick, at the rate the host received them; on the page's own clock the
  // rate also carries the change of its latency over the window (under load).
  check(rate >= 990, `the scope receives ${rate.toFixed(1)} samples per second of the host's clock over ${((last[3] - first[3]) / 1000).toFixed(2)} s (>= 990)`);
  check(pageRate >= 950, `... ${pageRate.toFixed(1)} per second of the page's clock (>= 950: its latency may grow by 50 ms in 5 s)`);
  check(lost === 0 && first[2] > 0, `every tick of the window arrived (${last[2] - first[2]} ticks, ${lost} lost)`);

  // A tap (the paper's 0.3 rad/s) moves the ball; the loop brings it back.
  const before = await page.evaluate(() => window.dash.stats.samples);
  r = await clickAndReply(page, "#tap");
  check(r.ok, `tap (${r.text})`);
  await sleep(5000);
  const after = await page.evaluate((b) => {
    const w = window.dashWindow(8);
    const n = window.dash.stats.samples - b;
    const th = w.th1.slice(-n);
    return { peak: Math.max(...th.map(Math.abs)), end: Math.abs(th[th.length - 1]), mode: window.dash.mode };
  }, before);
  check(after.peak > 0.01, `the tap moved the ball (peak |theta1| ${after.peak.toFixed(4)} rad)`);
  check(after.end < 0.004 && after.mode === 1, `the loop brought it back (|theta1| ${after.end.toFixed(4)} rad after 5 s, balancing)`);

  // A second page (after the figures, which are one page's): the same board, the same table.
  const page2 = await openPage(url);
  await until(page2, () => window.dash.params.length > 0 && window.dash.pages === 2, null, 10000, "a second page connects and both know it");
  const sat2 = await page2.evaluate(() => window.dash.params.find((p) => p.name === "controller.saturation_v").value);
  check(sat2 === 15, "the second page shows the value the first set");

  // Record, then replay it with the simulation overlaid.
  await page.fill("#rec-name", "browser-run");
  await page.fill("#rec-duration", "2");
  await page.uncheck("#rec-start");
  await page.click("#record");
  await until(page, () => /recorded browser-run/.test(document.getElementById("rec-status").textContent), null, 15000, "the recording is written");
  const links = await page.$$eval("#rec-status a", (as) => as.map((a) => a.textContent));
  check(links.includes("summary.json") && links.includes("trajectory.csv"), "the page links the recording's files");
  const summary = JSON.parse(fs.readFileSync(path.join(results, "browser-run", "summary.json"), "utf8"));
  check(summary.ticks === 2000 && summary.link.missing_ticks === 0 && summary.mode === "rig",
        `the recording is ballwheel-link record's format (${summary.ticks} ticks, ${summary.link.missing_ticks} missing)`);
  check(summary.link.parameters["controller.saturation_v"] === 15, "it holds the board's parameters as the page set them");
  await until(page, () => [...document.getElementById("replay-b").options].some((o) => o.value === "browser-run"), null, 5000, "the replay list has it");
  await page.selectOption("#replay-b", "sim-paper");
  await page.selectOption("#replay-a", "browser-run");
  await until(page, () => /replay browser-run with sim-paper/.test(document.getElementById("source").textContent), null, 5000, "replay A with B overlaid");
  const rp0 = await wheelPixels(page);
  await sleep(300);
  check(rp0 !== await wheelPixels(page), "the replay animates");
  await page.screenshot({ path: path.join(out, "dashboard-replay.png"), fullPage: true });
  await page.click("#replay-live");
  await sleep(500);
  await page.screenshot({ path: path.join(out, "dashboard.png"), fullPage: true });

  // Closing the page while armed: the board's rule (its loop does not need the link).
  await page.close();
  await sleep(500);
  check(await page2.evaluate(() => window.dash.mode) === 1, "page 1 closed while armed: the board still balances (page 2 sees it)");
  check(/closing it or losing the link\s+does not stop the motor/.test(await page2.textContent("#armed-text")), "the page says so");
  await page2.close();
  await browser.close();
  browser = null;
  await stop(dash);
  const g = run(link, ["params", "get", "controller.saturation_v", "--port", port]);
  check(g.code === 0 && /=\s+15 V/.test(g.out), `ballwheel-link params get reads back the page's value (${g.out.trim()})`);
  const tail = run(link, ["record", "--port", port, "--duration", "0.2", "--out", path.join(out, "after-dashboard"), "--no-plots", "--quiet"]);
  const tailRows = fs.existsSync(path.join(out, "after-dashboard", "trajectory.csv"))
    ? fs.readFileSync(path.join(out, "after-dashboard", "trajectory.csv"), "utf8").trim().split("\n") : [];
  const head = (tailRows[0] || "").split(",");
  const modeCol = head.indexOf("mode");
  check(tail.code === 0 && tailRows.length > 100 && tailRows.slice(1).every((l) => l.split(",")[modeCol] === "1"),
        "the dashboard gone while armed: the board goes on balancing");
  await stop(rig);
  const lateLine = rig.lines.find((l) => / late /.test(l)) || "";
  numbers.rig_report = lateLine;
  fs.writeFileSync(path.join(out, "dashboard-numbers.json"), JSON.stringify(numbers, null, 2) + "\n");
  console.log(`numbers: ${JSON.stringify(numbers)}`);
}

// ---------------------------------------------------------------- qemu
async function qemuTest() {
  const link = opt("link"), qemu = opt("qemu"), elf = opt("elf");
  const qport = await freePort();
  const q = start(qemu, ["-M", "netduinoplus2", "-nographic", "-monitor", "none", "-serial", `tcp:127.0.0.1:${qport},server=on,wait=off`,
                         "-semihosting-config", "enable=on,target=native", "-icount", "shift=3,align=off,sleep=off", "-kernel", elf], "qemu");
  await sleep(500);
  const port = `tcp:127.0.0.1:${qport}`;
  const list = run(link, ["params", "list", "--port", port, "--timeout", "5000"]);
  check(list.code === 0, `ballwheel-link params list against QEMU (${list.err.trim()})`);
  const names = list.out.split("\n").filter((l) => /^\s*\d+\s+\S+\s+=/.test(l)).map((l) => l.trim().split(/\s+/)[1]);
  const results = path.join(out, "results-qemu");
  fs.mkdirSync(results, { recursive: true });
  const dash = start(link, ["dashboard", "--port", port, "--timeout", "5000", "--http", "127.0.0.1:0", "--results", results,
                            "--web", path.join(web, "page"), "--uplot", path.join(web, "node_modules", "uplot", "dist")], "dashboard");
  const url = await waitLine(dash, "dashboard: open ", 15000);
  await openBrowser();
  const page = await openPage(url);
  await until(page, () => window.dash.hello && window.dash.params.length > 0 && window.dash.stats.samples > 200, null, 20000,
              "the emulator's Hello, parameters and telemetry reach the page");
  const hello = await page.evaluate(() => window.dash.hello);
  check(hello && /emulator/.test(hello.image), `the page shows the emulator image (${hello && hello.image})`);
  const rows = await page.evaluate(() => window.dash.params.map((p) => p.name));
  check(names.length > 20 && JSON.stringify(rows) === JSON.stringify(names), `every parameter row (${rows.length})`);
  check(!(await page.isVisible("#virtual")), "no rig actions offered: the emulator is a board");
  const r = await clickAndReply(page, "button[data-command=arm]");
  check(!r.ok && /refused/.test(r.text), `arm on QEMU's synthetic sensor: the board's reason (${r.text})`);
  const px0 = await wheelPixels(page);
  await page.screenshot({ path: path.join(out, "dashboard-qemu.png"), fullPage: true });
  check(px0.length > 1000, "the drawing renders");
  await page.close();
  await browser.close();
  browser = null;
  await stop(dash);
  await stop(q);
}

const timer = setTimeout(() => { failures.push("the test's time budget (240 s) ran out"); finish(); }, 240000);
async function finish() {
  clearTimeout(timer);
  try { if (browser) await browser.close(); } catch { /* gone */ }
  await Promise.all(children.map(stop));
  console.log(`${checks - failures.length} passed, ${failures.length} failed`);
  for (const f of failures) console.log(`  failed: ${f}`);
  process.exit(failures.length === 0 ? 0 : 1);
}
(mode === "qemu" ? qemuTest() : rigTest()).catch((e) => { failures.push(`error: ${e.stack || e}`); }).finally(finish);
