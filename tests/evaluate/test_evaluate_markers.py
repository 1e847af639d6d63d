"""``evaluate -o DIR`` resumed, or over a marker a person edited: the marker is a claim, not
proof (streamplace.outdir seals what evaluate wrote), so no file of the person's is ever
replaced or deleted, whatever the marker says."""

from __future__ import annotations

import hashlib
import itertools
import json
from pathlib import Path
from typing import Any

import pytest
from click.testing import CliRunner, Result
from forgery import forged_marker, person_files, plant, unchanged
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from profiles import examples

import streamplace.evaluate.report as report_module
from streamplace.cli import main
from streamplace.outdir import marker_path

#: each test runs evaluate on a lab
pytestmark = pytest.mark.slow

SMALL = ["--epochs", "3,2", "--layers", "32,16", "--normalizations", "local"]
SMALL += ["--baselines", "none", "--no-fine-tune", "--no-progress"]
#: The person's files a forged marker may name: evaluate's own output names among them.
NAMES = [
    "report.md",
    "results.csv",
    "results.json",
    "notes.txt",
    "figures/mine.png",
    "figures/accuracy-vs-acceptance.png",
    "figures/timeline.png",
    "cache/notes.txt",
]


def _evaluate(logs: list[Path], out: Path, *extra: str) -> Result:
    return CliRunner().invoke(main, ["evaluate", *map(str, logs), "-o", str(out), *SMALL, *extra])


@pytest.fixture(scope="module")
def genuine(lab_logs: list[Path], tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """The marker of a report folder evaluate wrote (another folder than the forger's)."""
    out = tmp_path_factory.mktemp("genuine") / "report"
    assert _evaluate(lab_logs, out).exit_code == 0
    doc: dict[str, Any] = json.loads(marker_path(out, "evaluate").read_text())
    return doc


def test_a_resumed_evaluate_never_replaces_a_file_put_under_a_name_it_had_not_written(
    lab_logs, tmp_path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Interrupted after its figures and before report.md: a report.md a person then puts
    there is refused by the resumed run, which completes once it is moved away."""
    out = tmp_path / "report"

    def interrupt(*args: object, **kw: object) -> str:
        raise KeyboardInterrupt

    with monkeypatch.context() as patch:
        patch.setattr(report_module, "report_markdown", interrupt)
        stopped = _evaluate(lab_logs, out)
    assert stopped.exit_code == 130  # as after Ctrl-C
    assert (out / "figures" / "timeline.png").is_file() and not (out / "report.md").exists()
    (out / "report.md").write_bytes(b"# the person's report\n")
    resumed = _evaluate(lab_logs, out)
    assert resumed.exit_code == 2
    assert f"{out / 'report.md'}: not written by evaluate" in resumed.stderr
    assert resumed.stderr.count("\n") == 1
    assert (out / "report.md").read_bytes() == b"# the person's report\n"
    (out / "report.md").rename(tmp_path / "kept.md")
    again = _evaluate(lab_logs, out)  # its own figures are still its own: no --force
    assert again.exit_code == 0, again.stderr
    assert "reused the results" in again.stderr


_examples = itertools.count()


@settings(
    max_examples=examples(8),
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(files=person_files(NAMES), force=st.booleans(), draw=st.data())
def test_a_forged_marker_never_costs_a_persons_file(
    lab_logs, tmp_path, genuine, files: dict[str, bytes], force: bool, draw: st.DataObject
) -> None:
    """Pending names, the person's own digests, copied seals, their subfolders, traversals:
    whatever evaluate does (refuse, or write beside), each of their files keeps its bytes."""
    root = tmp_path / str(next(_examples))
    out = root / "report"
    out.mkdir(parents=True)
    outside = {"outside.txt": b"a person's file beside the report folder\n"}
    (root / "outside.txt").write_bytes(outside["outside.txt"])
    plant(
        out,
        files,
        marker_path(out, "evaluate"),
        draw.draw(forged_marker("evaluate", files, genuine)),
    )
    result = _evaluate(lab_logs, out, *(["--force"] if force else []))
    assert result.exit_code in (0, 2), result.output
    assert "Traceback" not in result.stderr
    assert unchanged(out, files) == []
    assert unchanged(root, outside) == []


def _hand_edited(out: Path, claim: str, fmt: int, person: Path) -> None:
    """The marker of a real run, edited by hand to claim the ``person``'s file."""
    doc = json.loads(marker_path(out, "evaluate").read_text())
    rel = person.relative_to(out).as_posix()
    sha = hashlib.sha256(person.read_bytes()).hexdigest()
    if fmt == 1 and doc["format"] != 1:  # the older shape: plain digests, lists
        files = {n: v[0] for n, v in doc["files"].items()}
        doc = {**doc, "format": 1, "files": files, "folders": list(doc["folders"])}
        doc["pending"] = []
    if claim == "pending":
        doc["pending"] = [rel]
    elif claim == "sha":
        doc["files"][rel] = sha if fmt == 1 else [sha]
    elif fmt == 1:
        doc["folders"].append("figures")
    else:
        doc["folders"]["figures"] = sha
    marker_path(out, "evaluate").write_text(json.dumps(doc))


@pytest.mark.parametrize("fmt", [1, 2])
@pytest.mark.parametrize(
    ("claim", "name"),
    [("pending", "report.md"), ("sha", "results.csv"), ("folder", "figures/mine.png")],
)
def test_a_hand_edited_marker_never_costs_a_persons_file(
    lab_logs, tmp_path, claim: str, name: str, fmt: int
) -> None:
    out = tmp_path / "report"
    assert _evaluate(lab_logs, out).exit_code == 0
    person = out / name
    person.write_bytes(b"the person's own file\n")
    _hand_edited(out, claim, fmt, person)
    result = _evaluate(lab_logs, out, "--force")
    assert result.exit_code in (0, 2), result.output
    assert person.read_bytes() == b"the person's own file\n"
    if fmt == 1:  # an older marker proves nothing: its first file is refused
        assert result.exit_code == 2 and ": not written by evaluate" in result.stderr
    elif name != "figures/mine.png":
        assert f"{person}: not written by evaluate" in result.stderr
    else:  # a subfolder of the person's: evaluate writes beside their figure
        assert result.exit_code == 0 and (out / "figures" / "timeline.png").is_file()
