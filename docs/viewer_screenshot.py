"""Screenshot a recording in Rerun's native viewer, as it opens with its default blueprint.

    xvfb-run -a -s "-screen 0 1600x1000x24" python docs/viewer_screenshot.py FILE.rrd OUT.png \
        --time 2

The viewer runs headless in a window of `--size` pixels (on a machine without a display, under
Xvfb; `--renderer vulkan` works with Mesa's software driver), opens the file, pauses at `--time`
seconds of `sim_time` and saves the window. Loading takes a while with software rendering:
`--wait` seconds before the first picture.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import rerun as rr


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("recording")
    parser.add_argument("output")
    parser.add_argument("--time", type=float, default=0.0, help="sim_time to show [s]")
    parser.add_argument("--size", default="1600x1000", help="window size in pixels")
    parser.add_argument("--wait", type=float, default=20.0, help="loading time [s]")
    parser.add_argument("--renderer", default="vulkan")
    arguments = parser.parse_args()
    if not os.path.isfile(arguments.recording):
        print(f"error: recording not found: {arguments.recording}", file=sys.stderr)
        return 1
    viewer = rr.Viewer.spawn(
        headless=True,
        hide_welcome_screen=True,
        executable_path=os.path.join(os.path.dirname(sys.executable), "rerun"),
        extra_args=["--window-size", arguments.size, "--renderer", arguments.renderer],
    )
    try:
        viewer.open(os.path.abspath(arguments.recording))
        time.sleep(arguments.wait)
        viewer.set_time("sim_time", duration=arguments.time, play_state="paused")
        time.sleep(4.0)  # a few frames at the new time
        viewer.save_screenshot(os.path.abspath(arguments.output))
    finally:
        viewer.quit()
    print(arguments.output)
    return 0


if __name__ == "__main__":
    sys.exit(main())
