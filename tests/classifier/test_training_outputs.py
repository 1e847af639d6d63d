"""The library's training and drawing calls never write over an input, whoever calls them
(the command line guards its outputs too, but a script calling the library does not)."""

from __future__ import annotations

from pathlib import Path

import pytest
from builders import small_model, synthetic_rows, write_sequence

from streamplace.classifier.training import draw_filters, train_model
from streamplace.errors import UsageError
from streamplace.logs.pack import pack


def test_train_model_never_writes_over_a_log_nor_the_model_over_its_frozen_twin(
    tmp_path: Path,
) -> None:
    seq = write_sequence(tmp_path / "freiburg" / "seq1_cloudy1", synthetic_rows(12))
    log = pack([seq], tmp_path / "a.mcap", progress=False).output
    before = log.read_bytes()
    link = tmp_path / "link.mcap"
    link.symlink_to(log)
    for output in (log, tmp_path / "a.mcap"):
        with pytest.raises(UsageError, match="the output is also an input"):
            train_model([log], output, force=True)
    with pytest.raises(UsageError, match="the output is also an input"):
        train_model([link], log, force=True)
    model = tmp_path / "m.safetensors"
    with pytest.raises(UsageError, match="the output is also an input"):
        train_model([log], model, force=True, frozen_output=model)
    assert log.read_bytes() == before and not model.exists()


def test_draw_filters_never_draws_over_the_model(tmp_path: Path) -> None:
    model = small_model(tmp_path / "m.safetensors")
    before = model.read_bytes()
    with pytest.raises(UsageError, match="the output is also an input"):
        draw_filters(model, model, force=True)
    assert model.read_bytes() == before
