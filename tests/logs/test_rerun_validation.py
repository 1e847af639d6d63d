"""External validation: the rerun CLI (shipped in the rerun-sdk wheel) checks our MCAP logs."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

from processes import HANG
from rerun.chunk import RrdReader

from streamplace.logs import iter_frames
from streamplace.logs.pack import pack


def rerun(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    exe = shutil.which("rerun") or str(Path(sys.executable).parent / "rerun")
    assert Path(exe).exists(), "the rerun CLI ships in the rerun-sdk wheel; it must be installed"
    env = {**os.environ, "RERUN_ANALYTICS": "0"}
    return subprocess.run(
        [exe, *args], cwd=cwd, capture_output=True, text=True, env=env, timeout=HANG, check=False
    )


def test_mcap_check_and_convert(small_sequence: Path, tmp_path: Path) -> None:
    log = tmp_path / "small.mcap"
    pack([small_sequence], log, progress=False)
    check = rerun("mcap", "check", str(log), cwd=tmp_path)
    assert check.returncode == 0, check.stderr
    for topic in ("/camera/image", "/robot/pose", "/place/label", "/robot/odom"):
        assert topic in check.stdout
    assert "error" not in check.stdout.lower()

    rrd = tmp_path / "small.rrd"
    convert = rerun("mcap", "convert", str(log), "-o", str(rrd), cwd=tmp_path)
    assert convert.returncode == 0, convert.stderr
    verify = rerun("rrd", "verify", str(rrd), cwd=tmp_path)
    assert verify.returncode == 0, verify.stderr

    jpegs = [f.jpeg for f in iter_frames(log)]
    blobs: list[bytes] = []
    pose_rows = 0
    for chunk in RrdReader(rrd).stream().collect().stream():
        batch = chunk.to_record_batch()
        names = batch.schema.names
        if chunk.entity_path == "/camera/image" and "EncodedImage:blob" in names:
            for cell in batch.column("EncodedImage:blob").to_pylist():
                blobs.append(bytes(cell[0]))
        if chunk.entity_path == "/robot/pose" and "InstancePoses3D:translations" in names:
            pose_rows += batch.num_rows
    assert blobs == jpegs  # the images appear, byte for byte
    assert pose_rows == len(jpegs)  # and a pose per frame
