#!/usr/bin/env python3
"""Open a lasertwin Rerun recording in Rerun's own web viewer in headless Chromium, take
screenshots at a few trial times and check what a person would see.

    python tools/screenshot_recording.py RECORDING.rrd --out DIR [--times 0,20,90] [--max-s 30]

How: the .rrd is served over HTTP (with CORS) from this process; ``rerun --serve-web URL``
serves only the bundled web viewer (no gRPC proxy, which would keep a core busy); Chromium runs
headless with WebGL2 on a software rasteriser (WebGPU finds no adapter headless) and is driven
over the DevTools protocol (tools/cdp.py, standard library only).  The rasteriser is Mesa's
llvmpipe through ANGLE's GL backend when the machine has it (``--renderer auto``), with the page
composited in software (``--disable-gpu-compositing``), else Chromium's own SwiftShader: on this
2-core machine the viewer's frames cost about 2.5 times less CPU on llvmpipe (figures in the
README).  The trial time is set by typing into the time panel's time field.

Checks on each screenshot, on the default blueprint's view rectangles (:data:`VIEWS`, fractions
of the viewport measured on the layout of lasertwin.apps.viz.blueprint.trial_blueprint):

* heat: the close-up shows the colour map's hot colours (orange to yellow) in its middle, where
  the footprint is (at times given with ``--hot``);
* plots: every plot has coloured line pixels beyond its legend's (not empty axes);
* no empty view: the camera and section views have coloured pixels (image or overlays), the
  text view has text (a "No data" view has neither);
* a region-task recording (``--layout roi``): the scan view has its coloured outlines, the
  region's surface heat map shows hot colours somewhere (at ``--hot`` times), both maps are
  drawn, the plots and the legend as above;

and "fully drawn" is the first screenshot after opening at which all of them hold: its time
is reported (``--max-s``: fail if later).  Exit 0 when every check passes, 1 otherwise; a JSON
report goes to DIR/report.json.
"""

from __future__ import annotations

import argparse
import base64
import functools
import http.server
import io
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
import urllib.parse
import urllib.request
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from cdp import CdpError, DevTools  # noqa: E402

WIDTH, HEIGHT = 1600, 1000
CHROMIUM_FLAGS = ["--headless=new", "--no-sandbox", "--use-gl=angle", "--no-first-run", "--no-default-browser-check",
                  "--disable-background-timer-throttling", "--disable-renderer-backgrounding",
                  f"--window-size={WIDTH},{HEIGHT}", "--hide-scrollbars", "--mute-audio"]
# WebGL on a software rasteriser: Mesa's llvmpipe via ANGLE's GL-on-EGL backend (Chromium blocks
# software GL unless told otherwise), page composited on the CPU; or Chromium's SwiftShader.
RENDERER_FLAGS = {
    "llvmpipe": ["--use-angle=gl-egl", "--ignore-gpu-blocklist", "--disable-gpu-compositing"],
    "swiftshader": ["--use-angle=swiftshader", "--enable-unsafe-swiftshader"],
}
WEBGL_RENDERER_JS = ("(() => { const g = document.createElement('canvas').getContext('webgl2'); if (!g) return 'no WebGL2';"
                     " const e = g.getExtension('WEBGL_debug_renderer_info');"
                     " return e ? g.getParameter(e.UNMASKED_RENDERER_WEBGL) : g.getParameter(g.RENDERER); })()")

# View rectangles (x0, y0, x1, y1) as fractions of the viewport, for the default trial layout.
# Filled in by measure_layout() from the blueprint's shares and the viewer's chrome.
VIEWS: dict[str, tuple[float, float, float, float]] = {}


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_port(port: int, timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            with socket.create_connection(("127.0.0.1", port), timeout=0.5):
                return
        except OSError:
            time.sleep(0.2)
    raise RuntimeError(f"nothing listens on port {port} after {timeout_s:g} s")


class _CorsHandler(http.server.SimpleHTTPRequestHandler):
    def end_headers(self) -> None:
        self.send_header("Access-Control-Allow-Origin", "*")
        self.send_header("Cache-Control", "no-store")
        super().end_headers()

    def log_message(self, *args: object) -> None:
        pass


def serve_dir(directory: Path, handler: type = _CorsHandler) -> tuple[http.server.ThreadingHTTPServer, int]:
    port = free_port()
    server = http.server.ThreadingHTTPServer(("127.0.0.1", port), functools.partial(handler, directory=str(directory)))
    threading.Thread(target=server.serve_forever, daemon=True).start()
    return server, port


def rerun_binary() -> str:
    try:
        import rerun_cli

        exe = Path(rerun_cli.__file__).parent / "rerun"
        if exe.is_file():
            return str(exe)
    except ImportError:
        pass
    exe = shutil.which("rerun")
    if exe is None:
        raise RuntimeError("no rerun executable (pip install rerun-sdk)")
    return exe


def chromium_binary() -> str:
    for name in ("chromium", "chromium-browser", "google-chrome", "chrome"):
        exe = shutil.which(name)
        if exe:
            return exe
    raise RuntimeError("no Chromium (apt-get install -y chromium)")


def _stop(proc: subprocess.Popen | None) -> None:
    """Stop a process this script started, and its children (its own process group)."""
    if proc is None or proc.poll() is not None:
        return
    try:
        os.killpg(proc.pid, signal.SIGTERM)
        proc.wait(timeout=5)
    except (ProcessLookupError, subprocess.TimeoutExpired):
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass


# ---------------------------------------------------------------------------------------------- pixels
def _load(png: bytes):
    import numpy as np
    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)


def _rect(img, frac: tuple[float, float, float, float], shrink: float = 0.0):
    h, w = img.shape[:2]
    x0, y0, x1, y1 = frac
    dx, dy = shrink * (x1 - x0), shrink * (y1 - y0)
    return img[int((y0 + dy) * h):int((y1 - dy) * h), int((x0 + dx) * w):int((x1 - dx) * w)]


def colourful(px) -> int:
    """Pixels far from grey: max(r, g, b) - min(r, g, b) > 60."""
    return int(((px.max(axis=-1) - px.min(axis=-1)) > 60).sum())


def hot(px) -> int:
    """Pixels of the top of the "inferno" map (orange to yellow-white): r > 200, g > 90, b < 170, r > b + 60."""
    r, g, b = px[..., 0], px[..., 1], px[..., 2]
    return int(((r > 200) & (g > 90) & (b < 170) & (r > b + 60)).sum())


def dark(px) -> int:
    return int((px.max(axis=-1) < 110).sum())


def drawn_fraction(px) -> float:
    """Share of pixels that are neither the viewer's flat background (white or near-white) nor the
    mid-grey of an image still being decoded: dark or coloured pixels."""
    spread = px.max(axis=-1) - px.min(axis=-1)
    return float(((px.max(axis=-1) < 110) | (spread > 40)).mean())


def busy_fraction(px) -> float:
    """Share of pixels darker than the light theme's background (anything drawn)."""
    return float((px.max(axis=-1) < 225).mean())


def cpu_by_process(pgid: int) -> dict[str, float]:
    """CPU time [s] used so far by the processes of a process group (Linux /proc), by Chromium
    process type (browser, renderer, gpu-process, utility...)."""
    out: dict[str, float] = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat") as f:
                fields = f.read().rsplit(")", 1)[1].split()
            if int(fields[2]) != pgid:  # field 5 of stat: pgrp
                continue
            with open(f"/proc/{entry}/cmdline", "rb") as f:
                cmd = f.read().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        kind = next((w.split("=", 1)[1] for w in cmd.split() if w.startswith("--type=")), "browser")
        out[kind] = out.get(kind, 0.0) + (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")  # utime, stime
    return out


def cpu_seconds(pgid: int) -> float:
    """CPU time [s] used so far by every process of a process group (Linux /proc)."""
    return sum(cpu_by_process(pgid).values())


def check(png: bytes, views: dict, want_hot: bool) -> dict:
    """Per-view pixel counts and the pass/fail of each check on one screenshot."""
    img = _load(png)
    out: dict = {"views": {}, "failures": []}
    for name, frac in views.items():
        kind = name.split(":")[0]
        px = _rect(img, frac, 0.04)
        row = {"colourful": colourful(px)}
        if kind == "closeup":
            centre = _rect(img, frac, 0.25)
            row["hot_centre"] = hot(centre)
            if want_hot and row["hot_centre"] < 30:
                out["failures"].append(f"{name}: no hot colours in the middle of the close-up ({row['hot_centre']} px)")
            if row["colourful"] < 200:
                out["failures"].append(f"{name}: empty ({row['colourful']} coloured px)")
        elif kind == "plot":
            if row["colourful"] < 250:
                out["failures"].append(f"{name}: empty axes ({row['colourful']} coloured px < 250)")
        elif kind in ("image", "heatmap"):
            row["drawn"] = round(drawn_fraction(_rect(img, frac, 0.2)), 3)
            if row["drawn"] < 0.3:
                out["failures"].append(f"{name}: no image ({100 * row['drawn']:.0f} % of its middle drawn)")
            if kind == "heatmap":
                row["hot"] = hot(px)
                if want_hot and row["hot"] < 30:
                    out["failures"].append(f"{name}: no hot colours in the heat map ({row['hot']} px)")
        elif kind == "scene":
            if row["colourful"] < 200:
                out["failures"].append(f"{name}: empty ({row['colourful']} coloured px)")
        elif kind == "bench":
            row["busy"] = round(busy_fraction(px), 3)
            if row["busy"] < 0.05:
                out["failures"].append(f"{name}: empty ({100 * row['busy']:.0f} % drawn)")
        elif kind == "text":
            row["dark"] = dark(px)
            if row["dark"] < 1500:
                out["failures"].append(f"{name}: no text ({row['dark']} dark px)")
        out["views"][name] = row
    out["ok"] = not out["failures"]
    return out


def trial_views(adaptive: bool = True) -> dict[str, tuple[float, float, float, float]]:
    """View rectangles of lasertwin.apps.viz.blueprint.trial_blueprint in a 1600 x 1000 viewport, as
    fractions (x0, y0, x1, y1) of it: top bar 34 px, collapsed time panel 56 px at the bottom,
    a 24 px title bar per view; columns 11 : 9, rows as the blueprint's shares."""
    top, bottom, title = 34 / HEIGHT, 1 - 56 / HEIGHT, 24 / HEIGHT
    split = 11 / 20
    h = bottom - top
    left_rows = [4, 3, 2]
    lr = [top + h * sum(left_rows[:k]) / sum(left_rows) for k in range(len(left_rows) + 1)]
    right_rows = [3, 2, 2, 2, 2]
    rr_ = [top + h * sum(right_rows[:k]) / sum(right_rows) for k in range(len(right_rows) + 1)]
    half_l = split / 2
    mid_r = split + (1 - split) / 2
    views = {
        "closeup:specimen close-up": (0.0, lr[0] + title, half_l, lr[1]),
        "bench:bench": (half_l, lr[0] + title, split, lr[1]),
        "image:thermal camera": (0.0, lr[1] + title, half_l, lr[2]),
        "image:depth section": (half_l, lr[1] + title, split, lr[2]),
        "text:legend": (0.0, lr[2] + 2 * title, split, lr[3]),
        "plot:T_peak": (split, rr_[0] + title, 1.0, rr_[1]),
        "plot:error": (split, rr_[1] + title, 1.0, rr_[2]),
        "plot:d_f": (split, rr_[2] + title, mid_r, rr_[3]),
        "plot:spot radius": (mid_r, rr_[2] + title, 1.0, rr_[3]),
        "plot:I_peak": (split, rr_[3] + title, mid_r if adaptive else 1.0, rr_[4]),
        "plot:Laplacian": (split, rr_[4] + 2 * title, 1.0, rr_[5]),
    }
    if adaptive:
        views["plot:adaptive"] = (mid_r, rr_[3] + title, 1.0, rr_[4])
    return views


def roi_views(dwell: bool = True) -> dict[str, tuple[float, float, float, float]]:
    """View rectangles of lasertwin.apps.viz.blueprint.region_blueprint (as :func:`trial_views`): left
    rows 4 : 3 : 2 (the scan in 3-D; the region's surface heat beside its dose; the legend),
    right rows 3 : 2 : 2 : 2 (temperatures, spread, spot radius beside d_f, dwell shares)."""
    top, bottom, title = 34 / HEIGHT, 1 - 56 / HEIGHT, 24 / HEIGHT
    split = 11 / 20
    h = bottom - top

    def rows(shares: list[int]) -> list[float]:
        return [top + h * sum(shares[:k]) / sum(shares) for k in range(len(shares) + 1)]

    lr, rr_ = rows([4, 3, 2]), rows([3, 2, 2, 2] if dwell else [3, 2, 2])
    mid_r = split + (1 - split) / 2
    views = {
        "scene:scan": (0.0, lr[0] + title, split, lr[1]),
        "heatmap:region surface": (0.0, lr[1] + title, split / 2, lr[2]),
        "image:dose": (split / 2, lr[1] + title, split, lr[2]),
        "text:legend": (0.0, lr[2] + title, split, lr[3]),
        "plot:temperature": (split, rr_[0] + title, 1.0, rr_[1]),
        "plot:spread": (split, rr_[1] + title, 1.0, rr_[2]),
        "plot:spot radius": (split, rr_[2] + title, mid_r, rr_[3]),
        "plot:focus": (mid_r, rr_[2] + title, 1.0, rr_[3]),
    }
    if dwell:
        views["plot:dwell"] = (split, rr_[3] + title, 1.0, rr_[4])
    return views


# ---------------------------------------------------------------------------------------------- driving
class Session:
    """Web viewer + headless Chromium on one recording; stop() ends every process it started.

    ``renderer``: "llvmpipe", "swiftshader" or "auto" (llvmpipe if Chromium gets it, checked on
    a blank page, else SwiftShader); :attr:`webgl_renderer` names the one in use and
    :attr:`rrd_requested_at` is when the viewer asked for the file (time.monotonic())."""

    def __init__(self, rrd: Path, work: Path, renderer: str = "auto") -> None:
        self.procs: list[subprocess.Popen] = []
        self.rrd_requested_at: float | None = None
        session = self

        class Handler(_CorsHandler):
            def do_GET(self) -> None:
                if self.path.split("?")[0].endswith(".rrd") and session.rrd_requested_at is None:
                    session.rrd_requested_at = time.monotonic()
                super().do_GET()

        self.http, http_port = serve_dir(rrd.parent, Handler)
        rrd_url = f"http://127.0.0.1:{http_port}/{urllib.parse.quote(rrd.name)}"
        web_port = free_port()
        self.procs.append(subprocess.Popen(
            [rerun_binary(), "--serve-web", "--web-viewer-port", str(web_port), rrd_url],
            stdout=subprocess.DEVNULL, stderr=open(work / "rerun.log", "w"), start_new_session=True))
        wait_port(web_port, 20)
        self.viewer_url = f"http://127.0.0.1:{web_port}/?url={urllib.parse.quote(rrd_url, safe='')}&renderer=webgl"
        if renderer not in ("auto", *RENDERER_FLAGS):
            raise RuntimeError(f"renderer {renderer!r} is not one of auto, {', '.join(RENDERER_FLAGS)}")
        for name in (("llvmpipe", "swiftshader") if renderer == "auto" else (renderer,)):
            self._start_browser(work, name)
            self.webgl_renderer = str(self.dev.evaluate(WEBGL_RENDERER_JS))
            self.renderer = name
            if renderer != "auto" or name != "llvmpipe" or "llvmpipe" in self.webgl_renderer:
                break
            self.dev.close()
            _stop(self.procs.pop())
        self.dev.call("Emulation.setDeviceMetricsOverride", width=WIDTH, height=HEIGHT, deviceScaleFactor=1, mobile=False)

    def _start_browser(self, work: Path, renderer: str) -> None:
        dev_port = free_port()
        self.procs.append(subprocess.Popen(
            [chromium_binary(), *CHROMIUM_FLAGS, *RENDERER_FLAGS[renderer], f"--remote-debugging-port={dev_port}",
             f"--user-data-dir={work / ('profile-' + renderer)}", "about:blank"],
            stdout=subprocess.DEVNULL, stderr=open(work / f"chromium-{renderer}.log", "w"), start_new_session=True))
        wait_port(dev_port, 30)
        page = None
        deadline = time.monotonic() + 20
        while page is None and time.monotonic() < deadline:
            targets = json.load(urllib.request.urlopen(f"http://127.0.0.1:{dev_port}/json/list", timeout=5))
            page = next((t for t in targets if t.get("type") == "page"), None)
            time.sleep(0.2)
        if page is None:
            raise RuntimeError("Chromium shows no page target")
        self.dev = DevTools(page["webSocketDebuggerUrl"])

    def open(self) -> float:
        self.dev.call("Page.navigate", url=self.viewer_url)
        return time.monotonic()

    def screenshot(self, timeout_s: float = 120.0) -> bytes:
        return base64.b64decode(self.dev.call("Page.captureScreenshot", timeout_s=timeout_s, format="png")["data"])

    def click(self, x: float, y: float) -> None:
        for kind in ("mousePressed", "mouseReleased"):
            self.dev.call("Input.dispatchMouseEvent", type=kind, x=x, y=y, button="left", clickCount=1)

    def key(self, key: str, code: str, vk: int, modifiers: int = 0) -> None:
        for kind in ("rawKeyDown", "keyUp"):
            self.dev.call("Input.dispatchKeyEvent", type=kind, key=key, code=code, windowsVirtualKeyCode=vk,
                          modifiers=modifiers)

    def set_time(self, seconds: float, field_xy: tuple[float, float]) -> None:
        """Type a time into the time panel's time field (select all, type, Enter)."""
        self.click(*field_xy)
        time.sleep(0.3)
        self.key("a", "KeyA", 65, modifiers=2)  # Ctrl+A
        self.dev.call("Input.insertText", text=f"{seconds:g}s")
        self.key("Enter", "Enter", 13)
        # park the pointer on the empty part of the top bar: no tooltip in the screenshot
        self.dev.call("Input.dispatchMouseEvent", type="mouseMoved", x=0.3 * WIDTH, y=15)

    def stop(self) -> None:
        try:
            self.dev.close()
        except Exception:
            pass
        for proc in self.procs:
            _stop(proc)
        self.http.shutdown()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("rrd", type=Path)
    ap.add_argument("--out", type=Path, required=True, help="folder for the screenshots and report.json")
    ap.add_argument("--times", default="", help="trial times [s] to screenshot after the first full draw, e.g. 20,90")
    ap.add_argument("--hot", default="", help="trial times [s] (of --times) whose close-up must show hot colours")
    ap.add_argument("--max-s", type=float, default=None, help="fail if not fully drawn this many s after opening")
    ap.add_argument("--give-up-s", type=float, default=240.0, help="stop waiting for a full draw after this long")
    ap.add_argument("--settle-s", type=float, default=60.0, help="how long a view may take to redraw after a time change")
    ap.add_argument("--pi", action="store_true", help="the recording has no adaptive plot")
    ap.add_argument("--layout", default="trial", choices=["trial", "roi", "roi-nodwell"],
                    help="the recording's default layout: a trial's or a region task's (with or without dwell plot)")
    ap.add_argument("--time-field", default="0.882,0.986", help="time field position (fractions of the viewport)")
    ap.add_argument("--renderer", default="auto", choices=["auto", *RENDERER_FLAGS],
                    help="WebGL rasteriser (auto: llvmpipe when Chromium gets it, else SwiftShader)")
    args = ap.parse_args(argv)
    rrd = args.rrd.resolve()
    if not rrd.is_file():
        print(f"screenshot_recording: no such file {rrd}", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    views = trial_views(adaptive=not args.pi) if args.layout == "trial" else roi_views(dwell=args.layout == "roi")
    times = [float(t) for t in args.times.split(",") if t.strip()]
    hot_times = {float(t) for t in args.hot.split(",") if t.strip()}
    fx, fy = (float(v) for v in args.time_field.split(","))
    report: dict = {"recording": str(rrd), "size_bytes": rrd.stat().st_size, "shots": []}
    work = Path(tempfile.mkdtemp(prefix="rrdshot-"))
    session = None
    try:
        session = Session(rrd, work, args.renderer)
        report["renderer"] = session.renderer
        report["webgl_renderer"] = session.webgl_renderer
        print(f"WebGL on {session.webgl_renderer} ({session.renderer})", flush=True)
        cpu0 = cpu_by_process(session.procs[-1].pid)
        t_open = session.open()
        drawn_at = None
        k = 0
        while time.monotonic() - t_open < args.give_up_s:
            time.sleep(1.0)
            try:
                png = session.screenshot()
            except CdpError as err:  # the page is busy ingesting: not drawn yet, ask again
                print(f"[{time.monotonic() - t_open:6.1f} s] {err}", flush=True)
                continue
            age = time.monotonic() - t_open
            by_kind = {kind: v - cpu0.get(kind, 0.0) for kind, v in cpu_by_process(session.procs[-1].pid).items()}
            cpu = sum(by_kind.values())
            res = check(png, views, want_hot=False)
            name = f"load_{k:02d}.png"
            (args.out / name).write_bytes(png)
            report["shots"].append({"file": name, "after_s": round(age, 1), "browser_cpu_s": round(cpu, 1), "ok": res["ok"],
                                    "failures": res["failures"]})
            print(f"[{age:6.1f} s, browser CPU {cpu:5.1f} s] {name}: {'drawn' if res['ok'] else '; '.join(res['failures'])}",
                  flush=True)
            k += 1
            if res["ok"]:
                drawn_at = age
                report["fully_drawn_browser_cpu_s"] = round(cpu, 1)
                report["fully_drawn_cpu_by_process_s"] = {kind: round(v, 1) for kind, v in by_kind.items() if v >= 0.05}
                break
        report["fully_drawn_s"] = drawn_at
        if session.rrd_requested_at is not None:  # the viewer's own start (its wasm) before it asks for the file
            report["recording_requested_s"] = round(session.rrd_requested_at - t_open, 1)
        report["load_average"] = [float(v) for v in open("/proc/loadavg").read().split()[:3]]
        ok = drawn_at is not None and (args.max_s is None or drawn_at <= args.max_s)
        for t in times:
            session.set_time(t, (fx * WIDTH, fy * HEIGHT))
            t_set = time.monotonic()
            while True:  # the views at a new time are drawn once its images are decoded
                time.sleep(2.0)
                png = session.screenshot()
                res = check(png, views, want_hot=t in hot_times)
                if res["ok"] or time.monotonic() - t_set > args.settle_s:
                    break
            name = f"t_{t:g}s.png"
            (args.out / name).write_bytes(png)
            report["shots"].append({"file": name, "trial_time_s": t, "ok": res["ok"], "failures": res["failures"],
                                    "views": res["views"]})
            print(f"[t = {t:g} s] {name}: {'ok' if res['ok'] else '; '.join(res['failures'])}", flush=True)
            ok = ok and res["ok"]
        report["ok"] = ok
    except (CdpError, RuntimeError, OSError) as err:
        report["ok"] = False
        report["error"] = str(err)
        print(f"screenshot_recording: {err}", file=sys.stderr)
        ok = False
    finally:
        if session is not None:
            session.stop()
        shutil.rmtree(work, ignore_errors=True)
        (args.out / "report.json").write_text(json.dumps(report, indent=1))
    drawn = report.get("fully_drawn_s")
    cpu = report.get("fully_drawn_browser_cpu_s")
    asked = report.get("recording_requested_s")
    print(f"{'OK' if ok else 'FAIL'}: {rrd.name} ({report['size_bytes'] / 1e6:.2f} MB) fully drawn "
          f"{'after %.1f s (browser CPU %.1f s)' % (drawn, cpu) if drawn is not None else 'never'}"
          f"{'' if asked is None else ', the viewer asked for the file after %.1f s' % asked}"
          f"{'' if args.max_s is None else ' (limit %g s)' % args.max_s}, renderer {report.get('renderer')}, "
          f"load average {' '.join(str(v) for v in report.get('load_average', []))}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
