"""Screenshot of a streamplace Rerun recording in the real viewer, headless.

The rerun viewer renders under Xvfb with Mesa's software Vulkan (llvmpipe), and applies
the blueprint sent with the recording. ``--focus A:B`` loops the playback over frames A..B
(a blueprint file passed beside the recording), so the camera, the bars and the map show
that moment; the tracks and series always show the whole replay. The pointer is moved to
the corner first (with xdotool, when installed), so no tooltip covers a view.
``--width`` scales the picture down and ``--colours`` quantizes it, for a small PNG.

    apt-get install -y xvfb xauth mesa-vulkan-drivers xdotool
    PYTHONPATH=. /work/venv/bin/python tools/screenshot.py /tmp/viewer/run.rrd -o shot.png
    PYTHONPATH=. /work/venv/bin/python tools/screenshot.py run.rrd -o docs/timeline.png \\
        --focus 120:124 --width 1600 --colours 128
"""

from __future__ import annotations

import argparse
import os
import shlex
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path


def recorded_layout(rrd: Path) -> tuple[list[str], list[tuple[float, float]]]:
    """The rooms of a recording (its truth track's static StateConfiguration) and its
    route (the static map route), to rebuild its blueprint."""
    from rerun.chunk import RrdReader

    from streamplace.viewer import paths
    from streamplace.viewer.colours import NON_ROOM_COLOURS

    track = "/" + paths.track("truth")
    rooms: list[str] = []
    route: list[tuple[float, float]] = []
    for chunk in RrdReader(rrd).stream().collect().stream():
        if not chunk.is_static:
            continue
        batch = chunk.to_record_batch()
        for name in batch.schema.names:
            if chunk.entity_path == track and name.endswith("StateConfiguration:values"):
                values = batch.column(name).to_pylist()[0]
                rooms = [str(v) for v in values if str(v) not in NON_ROOM_COLOURS]
            if chunk.entity_path == "/" + paths.ROUTE and name.endswith("LineStrips2D:strips"):
                for strip in batch.column(name).to_pylist()[0]:
                    route += [(float(x), float(y)) for x, y in strip]
    return rooms, route


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("rrd", type=Path, help="the recording (.rrd)")
    parser.add_argument("-o", "--out", type=Path, required=True, help="the PNG to write")
    parser.add_argument("--size", default="1600x900", help="window size in points (WxH)")
    parser.add_argument("--focus", help="A:B: loop the playback over frames A..B")
    parser.add_argument("--width", type=int, help="scale the PNG down to this width")
    parser.add_argument("--colours", type=int, help="quantize the PNG to this many colours")
    parser.add_argument("--timeout", type=float, default=180.0, help="seconds to wait")
    args = parser.parse_args()

    if not args.rrd.is_file():
        print(f"screenshot: {args.rrd}: no such recording", file=sys.stderr)
        return 2
    from streamplace.viewer.recording import viewer_executable

    rerun = viewer_executable()
    if rerun is None:
        print(
            "screenshot: the rerun viewer is not installed (pip install rerun-sdk)", file=sys.stderr
        )
        return 2
    xvfb = shutil.which("xvfb-run")
    if xvfb is None and not os.environ.get("DISPLAY"):
        print(
            "screenshot: no display and no xvfb-run; "
            "apt-get install -y xvfb xauth mesa-vulkan-drivers",
            file=sys.stderr,
        )
        return 2
    width, height = (int(v) for v in args.size.lower().split("x"))
    with tempfile.TemporaryDirectory(prefix="screenshot-") as tmp:
        files = [str(args.rrd)]
        if args.focus:
            from streamplace.viewer.recording import APPLICATION_ID, blueprint, route_bounds

            first, last = (int(v) for v in args.focus.split(":"))
            rbl = Path(tmp) / "focus.rbl"
            rooms, route = recorded_layout(args.rrd)
            bounds = route_bounds(route) if route else None
            blueprint(rooms, focus=(first, last), bounds=bounds).save(APPLICATION_ID, rbl)
            files.append(str(rbl))
        raw = Path(tmp) / "raw.png"
        viewer = [
            rerun,
            "--screenshot-to",
            str(raw),
            "--window-size",
            f"{width}x{height}",
            *files,
        ]
        script = shlex.join(viewer)
        if shutil.which("xdotool"):
            script = f"xdotool mousemove {width - 1} {height - 1} || true; exec {script}"
        env = {**os.environ, "RERUN_ANALYTICS": "0"}
        if xvfb is not None and not os.environ.get("SCREENSHOT_USE_DISPLAY"):
            cmd = [xvfb, "-a", "-s", f"-screen 0 {width}x{height}x24", "sh", "-c", script]
        else:
            cmd = ["sh", "-c", script]
        done = subprocess.run(
            cmd, env=env, capture_output=True, text=True, timeout=args.timeout, check=False
        )
        if done.returncode != 0 or not raw.exists():
            tail = (done.stderr or done.stdout).strip().splitlines()[-3:]
            print(f"screenshot: the viewer failed ({done.returncode}): {tail}", file=sys.stderr)
            return 1
        from PIL import Image

        image = Image.open(raw).convert("RGB")
        if args.width and image.width > args.width:
            image = image.resize(
                (args.width, round(image.height * args.width / image.width)), Image.LANCZOS
            )
        if args.colours:
            image = image.quantize(colors=args.colours, method=Image.Quantize.MEDIANCUT)
        image.save(args.out, optimize=True)
    print(f"wrote {args.out} ({args.out.stat().st_size // 1024} KB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
