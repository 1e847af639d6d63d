"""Greedy layer-wise DBN (thesis §5.4): layer 2 on layer 1's probabilities, code = top probs."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from streamplace.classifier.configs import DBNConfig
from streamplace.classifier.dbn import Normalizer, as_pixels, train_dbn
from streamplace.classifier.features import ZCA, local_normalize
from streamplace.classifier.rbm import train_rbm

SMALL = DBNConfig(layers=(24, 12), epochs=(2, 3), seed=7)


def images(n: int = 240, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    rooms = rng.random((3, 768)) * 255
    which = np.arange(n) % 3
    return (0.7 * rooms[which] + 0.3 * 255 * rng.random((n, 768))).astype(np.float32)


def sigmoid(z):
    return 1.0 / (1.0 + np.exp(-z))


@pytest.mark.slow
def test_second_layer_is_trained_on_first_layer_probabilities():
    x = images()
    dbn, errors = train_dbn(x, SMALL)
    assert [len(e) for e in errors] == [2, 3]
    configs = SMALL.rbm_configs()
    first, _ = train_rbm(torch.from_numpy(local_normalize(x)), configs[0])
    assert torch.equal(first.weights, dbn.rbms[0].weights)
    second, curve = train_rbm(
        first.hidden_probabilities(torch.from_numpy(local_normalize(x))), configs[1]
    )
    assert torch.equal(second.weights, dbn.rbms[1].weights)
    assert curve == errors[1]


def test_layers_are_gaussian_then_bernoulli_with_the_thesis_protocol():
    configs = DBNConfig().rbm_configs()
    assert [(c.n_visible, c.n_hidden, c.visible) for c in configs] == [
        (768, 256, "gaussian"),
        (256, 128, "bernoulli"),
    ]
    assert [c.epochs for c in configs] == [300, 100]
    assert [c.learning_rate for c in configs] == [0.002, 0.1]
    for c in configs:
        assert (c.batch_size, c.weight_decay) == (100, 0.0002)
        assert (c.sparsity_target, c.sparsity_cost, c.cd_k) == (0.02, 0.02, 1)
        assert (c.initial_momentum, c.final_momentum) == (0.5, 0.9)
    assert configs[0].seed != configs[1].seed


def test_code_is_top_layer_real_valued_probabilities():
    x = images(90)
    dbn, _ = train_dbn(x, SMALL)
    code = dbn.code(x).numpy()
    assert code.shape == (90, 12)
    v = local_normalize(x).astype(np.float64)
    for rbm in dbn.rbms:
        v = sigmoid(v @ rbm.weights.double().numpy() + rbm.hidden_bias.double().numpy())
    np.testing.assert_allclose(code, v, atol=1e-12)
    assert ((code > 0) & (code < 1)).all()
    assert len(np.unique(code)) > 100  # probabilities, not binary samples


@pytest.mark.slow
def test_frame_alone_gets_the_code_it_gets_in_a_batch():
    x = images(50)
    for normalization in ("local", "zca"):
        dbn, _ = train_dbn(x, DBNConfig(layers=(16, 8), epochs=(1, 1), normalization=normalization))
        batch = dbn.code(x).numpy()
        for i in (0, 33):
            np.testing.assert_allclose(dbn.code(x[i : i + 1]).numpy()[0], batch[i], atol=1e-12)


def test_same_seed_same_weights_other_seed_other_weights():
    x = images(150)
    a, _ = train_dbn(x, SMALL)
    b, _ = train_dbn(x, SMALL)
    c, _ = train_dbn(x, DBNConfig(layers=(24, 12), epochs=(2, 3), seed=8))
    for ra, rb, rc in zip(a.rbms, b.rbms, c.rbms, strict=True):
        assert torch.equal(ra.weights, rb.weights)
        assert not torch.equal(ra.weights, rc.weights)


@pytest.mark.slow
def test_zca_normalizer_whitens_locally_normalized_images():
    x = images(400, seed=3)
    norm = Normalizer.fit(x, "zca", epsilon=0.1)
    assert norm.zca is not None
    expected = norm.zca.transform(local_normalize(x))
    np.testing.assert_array_equal(norm(x), expected)
    fitted = ZCA.fit(local_normalize(x), epsilon=0.1)
    # the same whitening, scaled to unit mean variance per pixel (sigma = 1 of the first RBM)
    ratio = norm.zca.matrix / fitted.matrix
    np.testing.assert_allclose(ratio, ratio.flat[0], rtol=1e-4)
    assert ratio.flat[0] > 1.0
    np.testing.assert_allclose(norm(x).astype(np.float64).var(axis=0).mean(), 1.0, rtol=1e-4)
    # whitening decorrelates: off-diagonal covariance far below that of the input
    z = norm(x).astype(np.float64)
    cov_in = np.cov(local_normalize(x).T.astype(np.float64))
    cov_out = np.cov(z.T)
    off = ~np.eye(768, dtype=bool)
    assert np.abs(cov_out[off]).mean() < 0.2 * np.abs(cov_in[off]).mean()


def test_local_normalizer_has_no_parameters():
    x = images(20)
    norm = Normalizer.fit(x, "local", epsilon=0.1)
    assert norm.zca is None
    np.testing.assert_array_equal(norm(x), local_normalize(x))


def test_config_validation():
    config = DBNConfig(layers=(64, 32, 16), epochs=(3, 2, 1), normalization="zca", seed=5)
    assert config.to_json()["layers"] == [64, 32, 16]  # the model file reads it back
    with pytest.raises(ValueError, match="one epoch count per layer"):
        DBNConfig(layers=(256, 128), epochs=(300,))
    with pytest.raises(ValueError, match="normalization"):
        DBNConfig(normalization="pca")  # type: ignore[arg-type]


def test_train_refuses_wrong_width():
    with pytest.raises(ValueError, match="768"):
        train_dbn(np.zeros((10, 100), dtype=np.float32), SMALL)


def test_as_pixels():
    assert as_pixels(np.zeros((24, 32))).shape == (1, 768)
    assert as_pixels(np.zeros((5, 24, 32))).shape == (5, 768)
    assert as_pixels(np.zeros((5, 768))).dtype == np.float32
    with pytest.raises(ValueError, match="tiny images"):
        as_pixels(np.zeros((5, 32, 24)))


@pytest.mark.parametrize("seed", [-1, 2**32, True])
def test_seed_outside_the_range_is_refused(seed: int) -> None:
    with pytest.raises(ValueError, match=r"seed must be an integer in 0\.\.4294967295"):
        DBNConfig(seed=seed)
    assert DBNConfig(seed=2**32 - 1).seed == 2**32 - 1
