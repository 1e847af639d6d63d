"""What a path given to a command is, found once and handed on (nothing opens a path again
to find out): a ROS recording (:mod:`.recording`), an MCAP of another tool's Foxglove
messages (:mod:`.foxglove`), a folder that is neither a rosbag2 folder nor shaped as a COLD
sequence, or none of these (a streamplace log, a COLD sequence folder, Ullah et al. 2007).
:func:`recording_kind` says which, and :func:`~.source.open_source` takes its answer."""

from __future__ import annotations

from pathlib import Path


def recording_kind(path: Path) -> str | None:
    """How ``path`` is read, found once: ``"ros"`` (a ROS recording), ``"foxglove"`` (a
    Foxglove MCAP that is not a streamplace log), ``"folder"`` (a folder that is neither a
    rosbag2 folder nor shaped as a COLD sequence, :func:`looks_like_cold`: read as a
    recording, so that :func:`open_source` refuses it saying what a rosbag2 folder needs,
    and ``pack`` what each kind of folder needs, not only what COLD's needs), or None (a
    streamplace log, a COLD sequence folder). Give it to :func:`open_source` as ``kind``."""
    from streamplace.bags.foxglove import is_foxglove_mcap

    path = Path(path)
    if is_ros_recording(path):
        return "ros"
    if path.is_dir():
        return None if looks_like_cold(path) else "folder"
    return "foxglove" if path.suffix == ".mcap" and is_foxglove_mcap(path) else None


def is_recording(path: Path) -> bool:
    """Whether ``path`` is to be read as a recording of another tool (ROS, or a Foxglove
    MCAP that is not a streamplace log), not as a COLD sequence folder or a streamplace
    log (:func:`recording_kind`)."""
    return recording_kind(path) is not None


def looks_like_cold(folder: Path) -> bool:
    """Whether ``folder`` is shaped as a COLD sequence folder, rightly or not: named
    ``seq<N>_<cond><K>``, or holding ``localization/`` or ``std_cam/`` (COLD's reader then
    says precisely what it lacks)."""
    from streamplace.cold.names import SEQUENCE_RE

    folder = Path(folder)
    return (
        SEQUENCE_RE.match(folder.resolve().name) is not None
        or (folder / "localization").is_dir()
        or (folder / "std_cam").is_dir()
    )


def is_ros_recording(path: Path) -> bool:
    """Whether ``path`` looks like a ROS recording: a ``.bag`` or ``.db3`` file, a folder
    holding ``metadata.yaml``, a folder of ROS 1 ``.bag`` files (:func:`ros1_files`), or an
    ``.mcap`` whose profile is ``ros2``."""
    path = Path(path)
    if path.is_dir():
        return (path / "metadata.yaml").is_file() or bool(ros1_files(path))
    if path.suffix in (".bag", ".db3"):
        return True
    return path.suffix == ".mcap" and _mcap_profile(path) == "ros2"


def _mcap_profile(path: Path) -> str | None:
    """The profile an MCAP file's header states (None: not an MCAP, or unreadable)."""
    if not path.is_file():  # a pipe or a device: never opened here (it could block)
        return None
    try:
        with path.open("rb") as f:
            head = f.read(8 + 9 + 4 + 256)
    except OSError:
        return None
    if not head.startswith(b"\x89MCAP0\r\n") or len(head) < 8 + 9 + 4 or head[8] != 0x01:
        return None
    size = int.from_bytes(head[17:21], "little")
    return head[21 : 21 + size].decode("utf-8", "replace")


def ros1_files(folder: Path) -> list[Path]:
    """The ROS 1 ``.bag`` files a folder without ``metadata.yaml`` holds, in name order:
    one drive recorded in several files (``rosbag record --split``), read as one recording
    (rosbags merges their messages in time order, so the order of the names does not
    matter). Empty when it holds none, or has a ``metadata.yaml`` (a rosbag2 folder)."""
    if (folder / "metadata.yaml").is_file():
        return []
    try:
        return sorted(p for p in folder.iterdir() if p.suffix == ".bag" and p.is_file())
    except OSError:
        return []
