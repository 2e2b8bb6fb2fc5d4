"""Regenerate the screenshots of docs/viewer.md: the thesis program in the viewer.

    python -m tests.viewer.make_screenshot [--out docs/img]

Runs programs/thesis.rob on the simulated IRB-6, loads the recording into a
viewer, opens it in headless Chromium (DevTools protocol, real time) and saves
``viewer.png`` (the robot, the Run panel) and ``viewer-plots.png`` (the plots).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def run_program(path: Path):
    """Run a program (simulated time) and return (recording, error message or None)."""
    from robolang.control import Controller
    from robolang.errors import RobolangError
    from robolang.lang import Interpreter, parse

    text = path.read_text()
    controller = Controller(name=path.name, program=text)
    error = None

    def on_trace(event):
        if event.lineno is not None:
            controller.line = event.lineno

    try:
        Interpreter(parse(text, str(path)), controller, trace=on_trace).run()
    except RobolangError as exc:
        error = str(exc).splitlines()[0]
    finally:
        controller.close()
    return controller.recording(), error


def main(argv=None) -> int:
    from robolang.viewer import Viewer
    from tests.viewer.browser import CameraSpy, chromium
    from tests.viewer.cdp import Browser

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--program", type=Path, default=ROOT / "programs" / "thesis.rob")
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "img")
    ap.add_argument("--at", type=float, default=0.62, help="fraction of the run to show")
    args = ap.parse_args(argv)
    if chromium() is None:
        print("needs chromium (.ci/install-chromium.sh)", file=sys.stderr)
        return 1
    rec, error = run_program(args.program)
    print(f"{args.program.name}: {len(rec.t)} samples, {rec.t[-1]:.2f} s"
          + (f"; stopped: {error}" if error else ""))
    args.out.mkdir(parents=True, exist_ok=True)
    with Viewer(port=0, verbose=False) as viewer:
        spy = CameraSpy(viewer.server)
        viewer.load(rec)
        viewer.show_time(args.at * rec.t[-1])
        with Browser(chromium(), viewer.url, width=1280, height=800) as tab:
            end = time.monotonic() + 20
            while spy.camera is None and time.monotonic() < end:
                time.sleep(0.1)
            time.sleep(2.0)
            # dismiss viser's "software WebGL" notice (this machine has no GPU)
            tab.evaluate("(() => { const b = document.querySelector("
                         "'.mantine-Notification-closeButton, .mantine-Notification-root button');"
                         " if (b) b.click(); })()")
            time.sleep(1.0)
            tab.screenshot(str(args.out / "viewer.png"))
            tab.click_text("Run")
            tab.click_text("Plots")
            time.sleep(2.0)
            tab.screenshot(str(args.out / "viewer-plots.png"))
    print(f"wrote {args.out / 'viewer.png'} and {args.out / 'viewer-plots.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
