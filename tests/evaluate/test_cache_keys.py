"""The cache's keys are the digests of fixed documents: a change to how a key is asked for
(its function's parameters) must not change the key, or every cache already written is
recomputed. The versions are pinned here, so the keys depend on the documents alone."""

from __future__ import annotations

import pytest

from streamplace.evaluate import cache
from streamplace.evaluate.cache import RunDigest, record_key

PINNED = {"pinned": "1"}
TRAIN = RunDigest("lab/seq1_cloudy1", "a" * 64)
TEST = RunDigest("lab/seq1_night1", "b" * 64)


@pytest.fixture(autouse=True)
def pinned_versions(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(cache, "code_versions", lambda: PINNED)


def test_a_record_key_is_the_digest_of_the_same_document_as_before() -> None:
    key = record_key(
        model_sha256="m" * 64,
        frozen_sha256="f" * 64,
        train=TRAIN,
        test=TEST,
        replay={"threshold": 0.55, "lag": 1.0},
        baselines={"knn-l1": {"k": 1}},
        block=("train", "local", "lab/A cloudy"),
    )
    # the key of the same cell before record_key took its runs as RunDigest
    assert key == "74797f3c16e6b7468f6f3cabe00536b8ed687e771e163ab33eeafe50ff9e5c22"
    assert key == cache.cache_key(
        {
            "kind": "test",
            "model_sha256": "m" * 64,
            "frozen_sha256": "f" * 64,
            "train_run": "lab/seq1_cloudy1",
            "train_log_sha256": "a" * 64,
            "test_run": "lab/seq1_night1",
            "test_log_sha256": "b" * 64,
            "replay": {"threshold": 0.55, "lag": 1.0},
            "baselines": {"knn-l1": {"k": 1}},
            "block": ["train", "local", "lab/A cloudy"],
        }
    )


def test_a_record_key_without_a_frozen_model_is_as_before() -> None:
    key = record_key(
        model_sha256="m" * 64,
        frozen_sha256=None,
        train=TRAIN,
        test=TEST,
        replay={},
        baselines={},
        block=("all", "zca", "lab/A cloudy"),
    )
    assert key == "9d807ff4677c3d7137a2ed86b9c96bf0b5a57959b6506c19c0de1beef6570448"
