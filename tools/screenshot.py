"""Screenshot of a streamplace Rerun recording in the real viewer, headless.

The rerun viewer runs headless (``rerun --headless``: no window, no X server) on Mesa's
software Vulkan (llvmpipe), and this tool drives it through its control API
(``rerun.experimental.ViewerClient``). It takes the picture only when the viewer is ready,
never after a fixed time:

1. the viewer has loaded the whole recording (its list of sources still loading is empty);
2. it shows the recording's own blueprint: the views it lists are the views of
   :func:`streamplace.viewer.recording.blueprint` for the recording's rooms, not the single
   view and spinner of a viewer still loading, nor a layout of its own;
3. the time cursor is paused on the frame to show (``--focus A:B``: frame B, with A..B
   the loop selection; else the last frame);
4. the picture has stopped changing: screenshots taken every half second are identical
   for ``--settle`` seconds (every image decoded, every plot drawn).

The viewer is started as its own binary (not the ``rerun`` launcher, which would start it
as a child) in a process group of its own, and the group is ended on every way out, a
timeout included: the tool leaves nothing running.
``--width`` scales the picture down and ``--colours`` quantizes it, for a small PNG.

    apt-get install -y mesa-vulkan-drivers
    PYTHONPATH=. python tools/screenshot.py /tmp/viewer/run.rrd -o shot.png
    PYTHONPATH=. python tools/screenshot.py run.rrd -o docs/timeline.png \\
        --focus 120:124 --width 1600 --colours 128
"""

from __future__ import annotations

import contextlib
import importlib.util
import io
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import click

from streamplace.cli.options import output_option

if TYPE_CHECKING:
    from rerun.experimental import ViewerClient


class ScreenshotError(Exception):
    """One line for the user: what failed, and why."""


def recorded_rooms(rrd: Path) -> list[str]:
    """The rooms of a recording: its truth track's static StateConfiguration."""
    from rerun.chunk import RrdReader

    from streamplace.viewer import paths
    from streamplace.viewer.colours import NON_ROOM_COLOURS

    track = "/" + paths.track("truth")
    for chunk in RrdReader(rrd).stream().collect().stream():
        if not chunk.is_static or chunk.entity_path != track:
            continue
        batch = chunk.to_record_batch()
        for name in batch.schema.names:
            if name.endswith("StateConfiguration:values"):
                values = batch.column(name).to_pylist()[0]
                return [str(v) for v in values if str(v) not in NON_ROOM_COLOURS]
    raise ScreenshotError("not a streamplace recording (no truth track)")


def view_names(rooms: list[str]) -> list[str]:
    """The names of the views of the default blueprint for these rooms."""
    import rerun.blueprint as rrb

    from streamplace.viewer.blueprint import blueprint

    names: list[str] = []

    def walk(item: object) -> None:
        if isinstance(item, rrb.Container):
            for child in item.contents:
                walk(child)
        elif isinstance(item, rrb.View):
            names.append(str(item.name))

    walk(blueprint(rooms).root_container)
    return sorted(names)


def viewer_binary() -> str | None:
    """The viewer binary of the installed ``rerun-cli`` package, not its launcher."""
    spec = importlib.util.find_spec("rerun_cli")
    if spec is None or spec.origin is None:
        return None
    binary = Path(spec.origin).parent / "rerun"
    return str(binary) if binary.is_file() else None


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@contextlib.contextmanager
def headless_viewer(binary: str, size: tuple[int, int], log: Path) -> Iterator[ViewerClient]:
    """A headless viewer in its own process group, connected; the group ends on exit."""
    from rerun.experimental import ViewerClient

    port = free_port()
    # its server on the loopback only (the default is 0.0.0.0, every interface)
    cmd = [
        binary,
        "--headless",
        "--hide-welcome-screen",
        "--bind",
        "127.0.0.1",
        "--port",
        str(port),
    ]
    cmd += ["--window-size", f"{size[0]}x{size[1]}"]
    # RUST_LOG=error: the viewer's start-up notices (its address, "software rasterizer")
    # would otherwise show as toasts over the views
    env = {**os.environ, "RERUN_ANALYTICS": "0", "RERUN_APP_ONLY": "true", "RUST_LOG": "error"}
    with log.open("wb") as out:
        proc = subprocess.Popen(
            cmd, env=env, stdout=out, stderr=subprocess.STDOUT, start_new_session=True
        )
    try:
        deadline = time.monotonic() + 60.0
        while True:
            if proc.poll() is not None:
                tail = log.read_text(errors="replace").strip().splitlines()[-1:]
                raise ScreenshotError(f"the viewer exited ({proc.returncode}): {tail}")
            try:
                socket.create_connection(("127.0.0.1", port), timeout=0.2).close()
                break
            except OSError:
                if time.monotonic() > deadline:
                    raise ScreenshotError("the viewer did not start within 60 s") from None
                time.sleep(0.1)
        yield ViewerClient.connect(f"rerun+http://127.0.0.1:{port}/proxy")
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=10)


def wait_until_shown(client: ViewerClient, expected: list[str], deadline: float) -> tuple[str, int]:
    """Until the recording is loaded and its blueprint applied; return the recording's
    store id and last frame."""
    from streamplace.viewer import paths

    seen: tuple[list[str], list[str]] = ([], [])
    while time.monotonic() < deadline:
        state = client.get_state()
        names = sorted(v.name for v in state.views)
        loading = [s.status or s.name for s in state.loading]
        seen = (loading, names)
        frames = [
            t
            for r in state.recordings
            if r.store_id == state.active_recording
            for t in r.timelines
            if t.name == paths.FRAME_TIMELINE and t.end is not None
        ]
        if not loading and names == expected and frames and state.active_recording:
            return state.active_recording, int(frames[0].end or 0)
        time.sleep(0.2)
    loading, names = seen
    if loading:
        raise ScreenshotError(f"the viewer was still loading: {loading[0]}")
    raise ScreenshotError(
        f"the viewer shows {len(names)} views, not the recording's {len(expected)}: {names}"
    )


def settled_picture(client: ViewerClient, settle: float, deadline: float) -> bytes:
    """A screenshot, once screenshots half a second apart were identical for ``settle`` s."""
    from PIL import Image

    last: bytes | None = None
    since = time.monotonic()
    while True:
        png = client.take_screenshot()
        pixels = Image.open(io.BytesIO(png)).convert("RGB").tobytes()
        now = time.monotonic()
        if pixels != last:
            last, since = pixels, now
        elif now - since >= settle:
            return png
        if now > deadline:
            raise ScreenshotError(f"the picture did not stop changing for {settle} s")
        time.sleep(0.5)


@dataclass(frozen=True)
class Shot:
    """What to take: the recording, the window size, the frames to focus on (first, last;
    None: the last frame), and how long the picture must stay the same and all may take."""

    rrd: Path
    size: tuple[int, int]
    focus: tuple[int, int] | None
    settle: float
    timeout: float


def shoot(shot: Shot, binary: str, tmp: Path) -> bytes:
    from streamplace.viewer import paths

    deadline = time.monotonic() + shot.timeout
    rooms = recorded_rooms(shot.rrd)
    with headless_viewer(binary, shot.size, tmp / "viewer.log") as client:
        client.open(str(shot.rrd.resolve()))
        expected = view_names(rooms)
        store, last = wait_until_shown(client, expected, deadline)
        frame = last
        if shot.focus is not None:
            first, frame = shot.focus
            layout = client.get_blueprint(store_id=store).blueprint
            panel = layout.setdefault("/time_panel", {}).setdefault("TimePanelBlueprint", {})
            panel.update(time_selection={"min": first, "max": frame}, loop_mode="Selection")
            client.set_blueprint(layout, store_id=store)
            store, last = wait_until_shown(client, expected, deadline)
        client.set_time(
            paths.FRAME_TIMELINE,
            sequence=min(frame, last),
            play_state="paused",
            recording=store,
        )
        return settled_picture(client, shot.settle, deadline)


def _pair(text: str, sep: str, what: str, param: str) -> tuple[int, int]:
    """``A<sep>B`` as two integers, or a one-line usage error naming the option."""
    parts = text.lower().split(sep)
    try:
        a, b = (int(v) for v in parts)
    except ValueError:
        raise click.BadParameter(f"{text!r}: not {what}", param_hint=param) from None
    return a, b


@click.command(
    context_settings={"help_option_names": ["-h", "--help"]}, help=(__doc__ or "").split("\n\n")[0]
)
@click.argument("rrd", type=click.Path(path_type=Path))
@output_option(
    "--out", name="out", type=click.Path(path_type=Path), required=True, help="The PNG to write."
)
@click.option("--size", default="1600x900", show_default=True, help="Window size in pixels (WxH).")
@click.option("--focus", help="A:B: select frames A..B and show frame B  [default: the last frame]")
@click.option("--width", type=int, help="Scale the PNG down to this width.")
@click.option("--colours", type=int, help="Quantize the PNG to this many colours.")
@click.option(
    "--settle",
    type=float,
    default=2.0,
    show_default=True,
    help="Seconds the picture must stay the same.",
)
@click.option("--timeout", type=float, default=180.0, show_default=True, help="Seconds to wait.")
def main(
    rrd: Path,
    out: Path,
    size: str,
    focus: str | None,
    width: int | None,
    colours: int | None,
    settle: float,
    timeout: float,
) -> None:
    shot = Shot(
        rrd,
        _pair(size, "x", "WxH", "--size"),
        None if focus is None else _pair(focus, ":", "A:B", "--focus"),
        settle,
        timeout,
    )
    sys.exit(run(shot, out, width, colours))


def run(shot: Shot, out: Path, width: int | None, colours: int | None) -> int:
    """Take the picture and write it to ``out``: 0, or one line on stderr and 1 (2 when
    there is no recording or no viewer)."""
    if not shot.rrd.is_file():
        print(f"screenshot: {shot.rrd}: no such recording", file=sys.stderr)
        return 2
    binary = viewer_binary()
    if binary is None:
        print(
            "screenshot: the rerun viewer is not installed (pip install rerun-sdk)", file=sys.stderr
        )
        return 2
    from PIL import Image

    with tempfile.TemporaryDirectory(prefix="screenshot-") as tmp:
        try:
            png = shoot(shot, binary, Path(tmp))
        except ScreenshotError as exc:
            print(f"screenshot: {shot.rrd}: {exc}", file=sys.stderr)
            return 1
        except (ConnectionError, RuntimeError, TimeoutError) as exc:  # the viewer's answer
            reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            print(f"screenshot: {shot.rrd}: the viewer failed: {reason}", file=sys.stderr)
            return 1
    image: Image.Image = Image.open(io.BytesIO(png)).convert("RGB")
    if width and image.width > width:
        image = image.resize(
            (width, round(image.height * width / image.width)), Image.Resampling.LANCZOS
        )
    if colours:
        image = image.quantize(colors=colours, method=Image.Quantize.MEDIANCUT)
    image.save(out, optimize=True)
    print(f"wrote {out} ({out.stat().st_size // 1024} KB)")
    return 0


if __name__ == "__main__":
    main()
