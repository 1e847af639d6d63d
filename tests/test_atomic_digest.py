"""The digest of an input file (streamplace.atomic.file_sha256): one home, one name."""

from __future__ import annotations

import hashlib
from pathlib import Path

from streamplace.atomic import file_sha256


def test_the_digest_is_the_sha256_of_the_bytes_read_in_blocks(tmp_path: Path) -> None:
    data = bytes(range(256)) * 9000  # over two of the 1 MiB blocks read at a time
    path = tmp_path / "input.bin"
    path.write_bytes(data)
    assert file_sha256(path) == hashlib.sha256(data).hexdigest()
    (tmp_path / "empty").write_bytes(b"")
    assert file_sha256(tmp_path / "empty") == hashlib.sha256(b"").hexdigest()


def test_the_replay_names_the_same_function() -> None:
    from streamplace.replay import pipeline

    assert pipeline.file_sha256 is file_sha256
