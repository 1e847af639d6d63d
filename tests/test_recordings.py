"""Golden expectations of the short clips in recordings/ (made by tools/make_recordings.py)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from streamplace.logs import iter_frames

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO / "tools"))

from make_recordings import CLIPS, golden, make  # noqa: E402

RECORDINGS = REPO / "recordings"


@pytest.mark.parametrize("name", sorted(CLIPS))
def test_committed_clip_matches_its_golden_file(name: str) -> None:
    expected = json.loads((RECORDINGS / f"{name}.json").read_text())
    assert golden(RECORDINGS / f"{name}.mcap", CLIPS[name]) == expected


#: How far a render of a clip may be from the committed one, decoded, frame by frame: the
#: mean absolute difference over all pixel values (grey levels), and the share of values
#: more than ``FAR`` levels off. The renderer's floating point (numpy, OpenBLAS, OpenCV)
#: and the JPEG encoder take other SIMD paths on other CPUs, so the bytes are the same only
#: on one machine and library build. Measured here with the other paths forced (see
#: OTHER_KERNELS): 4 frames in 60 differ, by at most 5 levels, mean at most 0.0004.
MEAN_TOLERANCE = 0.5
FAR = 16
FAR_SHARE = 0.005

#: Environment that makes numpy, OpenBLAS, OpenCV and torch take the code paths of an
#: older x86 CPU (no AVX), as another machine would.
OTHER_KERNELS = {
    "NPY_DISABLE_CPU_FEATURES": "AVX512F AVX512CD AVX512_SKX AVX2 FMA3 AVX F16C",
    "OPENBLAS_CORETYPE": "Prescott",
    "OPENCV_CPU_DISABLE": "AVX2,FMA3,AVX,FP16,POPCNT",
    "ATEN_CPU_CAPABILITY": "default",
    "MKL_ENABLE_INSTRUCTIONS": "SSE4_2",
}


def pixels(log: Path) -> list[np.ndarray]:
    return [
        cv2.imdecode(np.frombuffer(f.jpeg, np.uint8), cv2.IMREAD_COLOR).astype(np.int16)
        for f in iter_frames(log)
    ]


def disagreements(a: list[np.ndarray], b: list[np.ndarray]) -> list[str]:
    """The frames of ``b`` farther from ``a`` than the tolerance, said as such."""
    if len(a) != len(b):
        return [f"{len(b)} frames, not {len(a)}"]
    out = []
    for k, (x, y) in enumerate(zip(a, b, strict=True)):
        d = np.abs(x - y)
        mean, far = float(d.mean()), float((d > FAR).mean())
        if x.shape != y.shape or mean > MEAN_TOLERANCE or far > FAR_SHARE:
            out.append(f"frame {k}: mean {mean:.4f}, {far:.2%} of values > {FAR} off")
    return out


def without_digest(doc: dict[str, object]) -> dict[str, object]:
    return {k: v for k, v in doc.items() if k != "jpeg_sha256"}


@pytest.mark.parametrize("name", sorted(CLIPS))
@pytest.mark.slow
def test_rendering_the_clip_again_agrees_with_the_committed_clip(name: str, tmp_path: Path) -> None:
    """On any machine: the same frames, times, labels and topics, and pixels within the
    tolerance (the JPEG bytes are the same only on a machine like the one that made it)."""
    expected = json.loads((RECORDINGS / f"{name}.json").read_text())
    again = make(name, CLIPS[name], tmp_path)
    assert without_digest(again) == without_digest(expected)
    problems = disagreements(pixels(RECORDINGS / f"{name}.mcap"), pixels(tmp_path / f"{name}.mcap"))
    assert problems == []


@pytest.mark.parametrize("name", sorted(CLIPS))
@pytest.mark.slow
def test_rendering_the_clip_twice_on_one_machine_gives_the_same_bytes(
    name: str, tmp_path: Path
) -> None:
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    first = make(name, CLIPS[name], tmp_path / "a")
    second = make(name, CLIPS[name], tmp_path / "b")
    assert first == second
    assert (tmp_path / "a" / f"{name}.mcap").read_bytes() == (
        tmp_path / "b" / f"{name}.mcap"
    ).read_bytes()


@pytest.mark.parametrize("name", sorted(CLIPS))
@pytest.mark.slow
def test_rendering_with_another_cpus_kernels_agrees_within_the_tolerance(
    name: str, tmp_path: Path
) -> None:
    env = {**os.environ, **OTHER_KERNELS, "OMP_NUM_THREADS": "1", "PYTHONPATH": str(REPO)}
    code = (
        "import sys; from pathlib import Path; sys.path.insert(0, 'tools'); "
        "from make_recordings import CLIPS, make; "
        f"make({name!r}, CLIPS[{name!r}], Path(sys.argv[1]))"
    )
    done = subprocess.run(
        [sys.executable, "-c", code, str(tmp_path)],
        cwd=REPO,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr
    problems = disagreements(pixels(RECORDINGS / f"{name}.mcap"), pixels(tmp_path / f"{name}.mcap"))
    assert problems == []


@pytest.mark.parametrize("name", sorted(CLIPS))
def test_the_tolerance_sees_a_changed_picture(name: str) -> None:
    """Not a tolerance that passes anything: the clip's frames shifted by one (the robot a
    few centimetres on), or a tenth darker, are far off."""
    frames = pixels(RECORDINGS / f"{name}.mcap")
    shifted = frames[1:] + frames[-1:]
    assert len(disagreements(frames, shifted)) > len(frames) // 2
    darker = [(f * 0.9).astype(np.int16) for f in frames]
    assert len(disagreements(frames, darker)) > len(frames) // 2


GOLDENS = sorted(RECORDINGS.glob("*.golden.json"))


def test_there_are_regression_clips_within_budget() -> None:
    clips = [g.with_name(g.name.removesuffix(".golden.json") + ".mcap") for g in GOLDENS]
    assert len(clips) >= 4 and all(c.is_file() for c in clips)
    assert sum(c.stat().st_size for c in clips) < 10e6
    assert all(len(json.loads(g.read_text())["frames"]) <= 200 for g in GOLDENS)


@pytest.mark.parametrize("golden", GOLDENS, ids=lambda p: p.name.removesuffix(".golden.json"))
def test_regression_clip_replays_as_its_golden(golden: Path, capsys) -> None:
    from streamplace.cli import CheckRequest, run_check

    clip = golden.with_name(golden.name.removesuffix(".golden.json") + ".mcap")
    code = run_check(CheckRequest(clip, RECORDINGS / "model.safetensors", golden))
    assert code == 0, capsys.readouterr().err


@pytest.mark.slow
def test_regression_clips_replay_as_their_goldens_with_another_cpus_kernels() -> None:
    """The goldens hold across machines: their posteriors are pinned to 6 decimals and
    compared within ``POSTERIOR_TOLERANCE``, which the last-bit differences of another CPU's
    kernels stay within (here forced by OTHER_KERNELS)."""
    env = {**os.environ, **OTHER_KERNELS, "OMP_NUM_THREADS": "1", "PYTHONPATH": str(REPO)}
    code = (
        "import sys; from pathlib import Path\n"
        "from streamplace.cli import CheckRequest, run_check\n"
        "for g in sys.argv[1:]:\n"
        "    clip = Path(g.removesuffix('.golden.json') + '.mcap')\n"
        "    code = run_check(CheckRequest(clip, Path(g).parent / 'model.safetensors', Path(g)))\n"
        "    print(code, g)\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", code, *map(str, GOLDENS)],
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stderr
    codes = [line.split()[0] for line in done.stdout.splitlines() if line.endswith(".json")]
    assert codes == ["0"] * len(GOLDENS), done.stdout


def test_a_format_3_model_still_replays_as_it_did(capsys) -> None:
    """A model file of format 3 (frozen codes + softmax, before fine-tuning) loads and
    replays a clip exactly as it did when that format was current: the golden pinned then."""
    from streamplace.classifier.modelfile import load_model
    from streamplace.cli import CheckRequest, run_check

    fixtures = REPO / "tests" / "fixtures"
    model = fixtures / "model-format3.safetensors"
    assert load_model(model).head == "frozen"
    code = run_check(
        CheckRequest(
            RECORDINGS / "twin3-night.mcap", model, fixtures / "twin3-night.format3.golden.json"
        )
    )
    assert code == 0, capsys.readouterr().err
