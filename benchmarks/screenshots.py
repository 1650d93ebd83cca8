"""Screenshots of built-in scenes in Rerun's web viewer, headless: how docs/images/ was made.

    python benchmarks/screenshots.py projectile bungee cradle   # -> docs/images/NAME-viewer.png
    python benchmarks/screenshots.py --wait 40 --out /tmp/shots orbits
    python benchmarks/screenshots.py --live fountain   # -> docs/images/fountain-live.png

Each scene is run with its defaults (``motes run NAME --out TMP.rrd``), served with
``motes view TMP.rrd --web`` (loopback only), opened in headless Chromium through Playwright
with software WebGL (``--use-angle=swiftshader``), given ``--wait`` seconds to load and draw,
and captured; with ``--live``, the scene is run with ``motes run NAME --serve --no-record`` and
the browser opened on the address it prints while it runs. The PNG is reduced to 256 colours
(Pillow) to stay small. Needs, besides motes: ``apt-get install -y chromium`` and
``pip install playwright`` (neither is a motes dependency; the test suite never opens a
browser: ``tests/system/test_viewer.py`` checks the recording).
"""

from __future__ import annotations

import argparse
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

CHROMIUM = "/usr/bin/chromium"
VIEWPORT = {"width": 1280, "height": 720}


def capture(name: str, out: Path, wait: float, port: int, web_port: int) -> Path:
    """Record built-in scene ``name``, serve it, screenshot the web viewer into
    ``out``/NAME-viewer.png."""
    with tempfile.TemporaryDirectory(prefix="motes-shot-") as folder:
        recording = Path(folder) / f"{name}.rrd"
        subprocess.run(["motes", "run", name, "--out", str(recording)], check=True,
                       stdout=subprocess.DEVNULL)  # fmt: skip
        server = subprocess.Popen(
            ["motes", "view", str(recording), "--web", "--port", str(port),
             "--web-port", str(web_port)],
            stdout=subprocess.PIPE, text=True,
        )  # fmt: skip
        try:
            assert server.stdout is not None
            line = server.stdout.readline()  # "serving FILE: open ADDRESS (Ctrl-C to stop)"
            address = line.split("open ", 1)[1].split(" ", 1)[0]
            time.sleep(3.0)  # the server binds its ports
            target = out / f"{name}-viewer.png"
            screenshot(address, target, wait)
        finally:
            server.terminate()
            server.wait(timeout=30)
    shrink(target)
    return target


def screenshot(address: str, target: Path, wait: float) -> None:
    """Open ``address`` in headless Chromium and save what it shows ``wait`` seconds later."""
    from playwright.sync_api import sync_playwright  # not a motes dependency

    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(
            executable_path=CHROMIUM, args=["--use-angle=swiftshader"]
        )
        page = browser.new_page(viewport=VIEWPORT)
        page.goto(address)
        page.wait_for_timeout(1000 * wait)
        page.screenshot(path=str(target))
        browser.close()


def capture_live(name: str, out: Path, wait: float, port: int, web_port: int) -> Path:
    """Run built-in scene ``name`` served live, screenshot the web viewer into
    ``out``/NAME-live.png ``wait`` seconds after opening it."""
    run = subprocess.Popen(
        ["motes", "run", name, "--serve", "--no-record", "--grpc-port", str(port),
         "--web-port", str(web_port)],
        stdout=subprocess.PIPE, text=True,
    )  # fmt: skip
    target = out / f"{name}-live.png"
    try:
        assert run.stdout is not None
        address = next(line for line in run.stdout if "watch live at" in line)
        address = address.split("watch live at ", 1)[1].strip()
        screenshot(address, target, wait)
    finally:
        run.send_signal(signal.SIGINT)  # the server keeps serving after the run until Ctrl-C
        run.wait(timeout=30)
    shrink(target)
    return target


def shrink(path: Path) -> None:
    """Reduce a PNG to 256 colours (the viewer's flat panels lose nothing to see)."""
    try:
        from PIL import Image
    except ImportError:
        return
    with Image.open(path) as image:
        small = image.convert("RGB").quantize(colors=256, method=Image.Quantize.MEDIANCUT)
    small.save(path, optimize=True)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenes", nargs="+", help="built-in scene names")
    parser.add_argument("--out", type=Path, default=Path(__file__).parents[1] / "docs" / "images")
    parser.add_argument("--wait", type=float, default=30.0, help="seconds to let the viewer draw")
    parser.add_argument("--port", type=int, default=9877, help="gRPC port of the server")
    parser.add_argument("--web-port", type=int, default=9091, help="HTTP port of the viewer")
    parser.add_argument("--live", action="store_true", help="watch a run served live instead")
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    for name in args.scenes:
        shoot = capture_live if args.live else capture
        path = shoot(name, args.out, args.wait, args.port, args.web_port)
        print(f"{path} ({path.stat().st_size // 1024} KB)", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
