"""Shared fixtures.

Tests that need the real COLD label files reach them through one setting: the environment
variable ``STREAMPLACE_SHARED`` (default: ``../shared`` beside the repository). When it is
missing, those tests skip on a developer machine and fail loudly under ``CI=true``.

The run's guard against a process left behind is :mod:`guard`.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

if os.environ.get("PYTEST_XDIST_WORKER"):
    # One BLAS/OpenMP thread a worker, set before torch and numpy load: the workers already
    # fill the cores, and two workers of two spinning threads each on two cores ran the
    # suite slower than one process. Children the tests start inherit it.
    for _name in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
        os.environ.setdefault(_name, "1")

if not os.environ.get("STREAMPLACE_STATE_DIR"):
    # The key sealing output markers (streamplace.outdir) lives in a folder of the run's, not
    # in the user's home; set here, in the controller, before the workers start, so that they
    # and every child the tests start share it.
    import atexit
    import shutil
    import tempfile

    _state = tempfile.mkdtemp(prefix="streamplace-state-")
    os.environ["STREAMPLACE_STATE_DIR"] = _state
    atexit.register(shutil.rmtree, _state, ignore_errors=True)

import profiles  # noqa: F401  (loads the Hypothesis profile in force)
import pytest
from guard import pytest_sessionfinish  # noqa: F401  (the hook, found here by name)

# The package is imported by the fixtures that need it, not here: the xdist controller loads
# this file too, and runs no test.

REPO = Path(__file__).resolve().parent.parent


def shared_root() -> Path:
    return Path(os.environ.get("STREAMPLACE_SHARED", REPO.parent / "shared"))


@pytest.fixture(scope="session")
def shared_dir() -> Path:
    """The shared folder holding ``data/cold-samples`` (real COLD label files)."""
    root = shared_root()
    if not (root / "data" / "cold-samples").is_dir():
        message = (
            f"STREAMPLACE_SHARED={root} has no data/cold-samples; "
            "set STREAMPLACE_SHARED to the folder holding the real COLD label files"
        )
        if os.environ.get("CI", "").lower() in ("1", "true", "yes"):
            pytest.fail(message)
        pytest.skip(message)
    return root


@pytest.fixture(scope="session")
def cold_samples(shared_dir: Path) -> Path:
    return shared_dir / "data" / "cold-samples"


@pytest.fixture
def small_sequence(tmp_path: Path) -> Path:
    """A flattened-layout sequence of 12 frames with odometry and a timing gap."""
    from builders import synthetic_rows, write_sequence

    from streamplace.cold import Pose

    rows = synthetic_rows(12)
    odom = [
        (t0 + 100_000_000 * k, Pose(0.1 * k, 0.0, 0.01 * k))
        for k in range(40)
        for t0 in [1_150_000_123_456_789_000]
    ]
    return write_sequence(tmp_path / "freiburg" / "seq1_cloudy1", rows, odom=odom)


@pytest.fixture(autouse=True)
def _restore_float_state() -> Iterator[None]:
    """Commands set torch's process-wide flush-to-zero at their entry; undo it after each test
    (hypothesis, rightly, refuses to run with subnormals flushed)."""
    yield
    import torch

    torch.set_flush_denormal(False)


@pytest.fixture(scope="session")
def lab(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """(a test log of two drives, a model trained on a third drive): small, but a real DBN,
    softmax and calibration (:mod:`replaylab`)."""
    from builders import small_config
    from replaylab import T0, write_log

    from streamplace.classifier.configs import DBNConfig
    from streamplace.classifier.training import train_model

    root = tmp_path_factory.mktemp("replay")
    train = write_log(root / "train.mcap", [("seq1_cloudy1", 1, T0)])
    test = write_log(
        root / "test.mcap",
        [("seq1_cloudy2", 2, T0 + 3_600 * 10**9), ("seq1_cloudy3", 3, T0 + 7_200 * 10**9)],
    )
    model = root / "model.safetensors"
    train_model([train], model, small_config(DBNConfig(layers=(32, 16), epochs=(5, 5), seed=0)))
    return test, model
