"""Tests of streamplace.classifier.rbm: CD-k updates, schedule, penalties, determinism,
the chapter-3 check."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import skimage.color
import skimage.data
import torch

from streamplace.classifier.configs import RBMConfig
from streamplace.classifier.features import ZCA
from streamplace.classifier.rbm import RBM, momentum_at, train_rbm
from streamplace.errors import ModelError, UsageError

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]


def _low_rank(n: int, v: int, rank: int, seed: int) -> torch.Tensor:
    """Unit-variance data on a rank-``rank`` subspace plus a little noise."""
    g = torch.Generator().manual_seed(seed)
    basis = torch.randn(rank, v, generator=g) / rank**0.5
    x = torch.randn(n, rank, generator=g) @ basis + 0.1 * torch.randn(n, v, generator=g)
    return (x / x.std()).float()


def _reference_train(data: torch.Tensor, cfg: RBMConfig) -> tuple[torch.Tensor, ...]:
    """The update equations of the rbm module docstring, written plainly (same random stream)."""
    g = torch.Generator().manual_seed(cfg.seed)
    v, h = cfg.n_visible, cfg.n_hidden
    w = torch.randn(v, h, generator=g) * cfg.weight_init_std
    b = torch.zeros(v)
    c = torch.full((h,), cfg.initial_hidden_bias)
    inc = torch.zeros(v, h)
    p, lam, lr = cfg.sparsity_target, cfg.sparsity_cost, cfg.learning_rate
    errors = []
    for epoch in range(cfg.epochs):
        x = data[torch.randperm(data.shape[0], generator=g)]
        mu = cfg.initial_momentum if epoch < cfg.momentum_switch_epoch else cfg.final_momentum
        err = 0.0
        for start in range(0, x.shape[0], cfg.batch_size):
            v0 = x[start : start + cfg.batch_size]
            m = v0.shape[0]
            h0 = torch.sigmoid(v0 @ w + c)
            ph, vn, hn = h0, v0, h0
            for k in range(cfg.cd_k):
                hs = (ph > torch.rand(m, h, generator=g)).float()
                vm = hs @ w.T + b
                if cfg.visible == "bernoulli":
                    vm = torch.sigmoid(vm)
                if k == 0:
                    err += float(((v0 - vm) ** 2).sum())
                if cfg.samples_visible and cfg.visible == "gaussian":
                    vn = vm + torch.randn(m, v, generator=g)
                elif cfg.samples_visible:
                    vn = (vm > torch.rand(m, v, generator=g)).float()
                else:
                    vn = vm
                hn = torch.sigmoid(vn @ w + c)
                ph = hn
            inc = mu * inc + lr * ((v0.T @ h0 - vn.T @ hn) / m - cfg.weight_decay * w)
            q = h0.mean(0)
            w = w + inc + lam * torch.outer(v0.mean(0), p - q)
            b = b + lr * (v0.mean(0) - vn.mean(0))
            c = c + lr * (h0.mean(0) - hn.mean(0)) + lam * (p - q)
        errors.append(err / (x.shape[0] * v))
    return w, b, c, torch.tensor(errors)


@pytest.mark.parametrize(
    "overrides",
    [
        {},
        {"negative_visible": "mean", "cd_k": 2, "momentum_switch_epoch": 1},
        {"visible": "bernoulli", "sparsity_cost": 0.5, "initial_hidden_bias": -1.0},
        {"visible": "bernoulli", "negative_visible": "sample", "weight_decay": 0.01},
    ],
)
def test_training_follows_the_documented_update_equations(overrides):
    settings = {
        "n_visible": 12,
        "n_hidden": 7,
        "epochs": 3,
        "batch_size": 16,
        "learning_rate": 0.05,
        "sparsity_cost": 0.1,
        "sparsity_target": 0.1,
        "seed": 5,
    }
    cfg = RBMConfig(**{**settings, **overrides})
    data = _low_rank(70, 12, 3, seed=1)  # 70 rows: a partial last minibatch of 6
    if cfg.visible == "bernoulli":
        data = torch.sigmoid(2 * data)
    model, errors = train_rbm(data, cfg)
    w, b, c, ref_errors = _reference_train(data, cfg)
    torch.testing.assert_close(model.weights, w, atol=2e-5, rtol=1e-4)
    torch.testing.assert_close(model.visible_bias, b, atol=2e-5, rtol=1e-4)
    torch.testing.assert_close(model.hidden_bias, c, atol=2e-5, rtol=1e-4)
    np.testing.assert_allclose(errors, ref_errors.numpy(), rtol=1e-4)


def test_same_seed_same_bits_other_seed_other_weights():
    data = _low_rank(450, 40, 5, seed=2)
    cfg = RBMConfig(n_visible=40, n_hidden=16, epochs=3, learning_rate=0.01, seed=11)
    a, errors_a = train_rbm(data, cfg)
    b, errors_b = train_rbm(data, cfg)
    for name, tensor in a.tensors().items():
        assert torch.equal(tensor, b.tensors()[name]), name
    assert errors_a == errors_b
    c, _ = train_rbm(
        data, RBMConfig(n_visible=40, n_hidden=16, epochs=3, learning_rate=0.01, seed=12)
    )
    assert not torch.equal(a.weights, c.weights)


@pytest.mark.slow
def test_gaussian_rbm_learns_structured_data():
    data = _low_rank(2000, 64, 6, seed=3)
    cfg = RBMConfig(
        n_visible=64, n_hidden=32, epochs=15, learning_rate=0.01, sparsity_cost=0.0, seed=1
    )
    model, errors = train_rbm(data, cfg)
    assert len(errors) == 15
    assert errors[-1] < 0.6 * errors[0]
    assert model.reconstruction_error(data) < 0.6


def test_bernoulli_rbm_learns_bars():
    rng = np.random.default_rng(0)
    images = np.zeros((1500, 8, 8), dtype=np.float32)
    for i in range(1500):
        rows = rng.random(8) < 0.25
        images[i, rows, :] = 1.0
    data = torch.from_numpy(images.reshape(1500, 64))
    cfg = RBMConfig(
        n_visible=64,
        n_hidden=16,
        visible="bernoulli",
        epochs=20,
        batch_size=50,
        learning_rate=0.1,
        sparsity_cost=0.0,
        seed=0,
    )
    model, errors = train_rbm(data, cfg)
    assert errors[-1] < 0.5 * errors[0]
    assert model.reconstruction_error(data) < 0.05


def test_sparsity_penalty_pulls_mean_activation_to_target():
    data = _low_rank(2000, 32, 4, seed=4)
    base = {"n_visible": 32, "n_hidden": 24, "epochs": 10, "learning_rate": 0.01, "seed": 3}
    free, _ = train_rbm(data, RBMConfig(sparsity_cost=0.0, **base))
    sparse, _ = train_rbm(data, RBMConfig(sparsity_cost=0.5, sparsity_target=0.05, **base))
    q_free = float(free.hidden_probabilities(data).mean())
    q_sparse = float(sparse.hidden_probabilities(data).mean())
    assert q_free > 0.3
    assert q_sparse < 0.12
    assert abs(q_sparse - 0.05) < 0.3 * abs(q_free - 0.05)


def test_weight_decay_shrinks_weights():
    data = _low_rank(1000, 32, 4, seed=5)
    base = {
        "n_visible": 32,
        "n_hidden": 16,
        "epochs": 8,
        "learning_rate": 0.01,
        "sparsity_cost": 0.0,
    }
    loose, _ = train_rbm(data, RBMConfig(weight_decay=0.0, **base))
    tight, _ = train_rbm(data, RBMConfig(weight_decay=3.0, **base))
    assert float(tight.weights.norm()) < 0.5 * float(loose.weights.norm())


def test_momentum_schedule():
    cfg = RBMConfig(initial_momentum=0.5, final_momentum=0.9, momentum_switch_epoch=5)
    assert [momentum_at(cfg, e) for e in range(7)] == [0.5] * 5 + [0.9] * 2
    assert momentum_at(RBMConfig(momentum_switch_epoch=0), 0) == 0.9


def test_thesis_defaults():
    cfg = RBMConfig()
    assert (cfg.n_visible, cfg.n_hidden, cfg.visible, cfg.batch_size) == (768, 256, "gaussian", 100)
    assert (cfg.learning_rate, cfg.weight_decay, cfg.cd_k) == (0.002, 0.0002, 1)
    assert (cfg.sparsity_target, cfg.sparsity_cost) == (0.02, 0.02)
    assert (cfg.initial_momentum, cfg.final_momentum, cfg.epochs) == (0.5, 0.9, 300)
    assert cfg.samples_visible  # Gaussian: sampled negative phase (Algorithm 2, line 8)
    assert not RBMConfig(visible="bernoulli").samples_visible


#: How far a row's hidden probabilities or reconstruction computed alone (a matrix-vector
#: product) may be from the same row computed in a batch (a matrix product): the two sum in
#: another order in float32, by how much depends on the CPU's BLAS kernels. Measured: 0 with
#: this machine's MKL kernels, up to 4.8e-7 with MKL's SSE4.2 and AVX2 kernels (those of
#: other x86 CPUs, e.g. an AMD EPYC).
ROW_TOLERANCE = 1e-5


def _row_alone_vs_in_a_batch() -> tuple[float, float]:
    """The largest difference of a row alone from the same row in a batch: of the hidden
    probabilities, of the reconstruction."""
    data = _low_rank(300, 768, 8, seed=6)
    model, _ = train_rbm(data[:200], RBMConfig(epochs=1, seed=2))
    batch = model.hidden_probabilities(data)
    assert batch.shape == (300, 256)
    hidden = max(
        float((model.hidden_probabilities(data[i : i + 1])[0] - batch[i]).abs().max())
        for i in (0, 1, 57, 299)
    )
    recon = model.reconstruct(data[:5])
    assert recon.shape == (5, 768)
    again = float((model.reconstruct(data[3:4])[0] - recon[3]).abs().max())
    return hidden, again


def test_a_single_row_agrees_with_the_same_row_in_a_batch():
    hidden, recon = _row_alone_vs_in_a_batch()
    assert hidden <= ROW_TOLERANCE and recon <= ROW_TOLERANCE, (hidden, recon)


@pytest.mark.parametrize("kernels", ["SSE4_2", "AVX2"])
@pytest.mark.slow
def test_a_single_row_agrees_with_a_batch_with_other_cpus_kernels(kernels: str):
    """MKL's kernels for another instruction set (``MKL_ENABLE_INSTRUCTIONS``), as on a CPU
    without this one's: the row alone and the batch then differ in their last bits, within
    the tolerance. (Without MKL, the setting changes nothing and the test still holds.)"""
    env = {
        **os.environ,
        "MKL_ENABLE_INSTRUCTIONS": kernels,
        "OMP_NUM_THREADS": "1",
        "PYTHONPATH": os.pathsep.join([str(REPO), str(REPO / "tests"), str(HERE)]),
    }
    code = "import test_rbm; print(*test_rbm._row_alone_vs_in_a_batch())"
    done = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300
    )
    assert done.returncode == 0, done.stderr
    hidden, recon = (float(v) for v in done.stdout.split())
    assert hidden <= ROW_TOLERANCE and recon <= ROW_TOLERANCE, (hidden, recon)


def test_returned_tensors_work_with_autograd():
    model, _ = train_rbm(_low_rank(100, 8, 2, seed=7), RBMConfig(n_visible=8, n_hidden=4, epochs=1))
    codes = model.hidden_probabilities(_low_rank(10, 8, 2, seed=8))
    head = torch.zeros(4, 3, requires_grad=True)
    (codes @ head).logsumexp(1).sum().backward()
    assert head.grad is not None and head.grad.abs().sum() > 0


def test_tensors_round_trip_and_bad_tensors():
    cfg = RBMConfig(n_visible=10, n_hidden=6, epochs=1)
    model, _ = train_rbm(_low_rank(120, 10, 2, seed=9), cfg)
    tensors = model.tensors()
    assert set(tensors) == {"weights", "visible_bias", "hidden_bias"}
    again = RBM.from_tensors(cfg, tensors)
    x = _low_rank(5, 10, 2, seed=10)
    assert torch.equal(again.hidden_probabilities(x), model.hidden_probabilities(x))
    with pytest.raises(ModelError, match="missing"):
        RBM.from_tensors(cfg, {"weights": tensors["weights"]})
    with pytest.raises(ModelError, match="unexpected"):
        RBM.from_tensors(cfg, {**tensors, "extra": torch.zeros(1)})
    with pytest.raises(ModelError, match="shape"):
        RBM.from_tensors(RBMConfig(n_visible=10, n_hidden=7), tensors)
    with pytest.raises(ModelError, match="float32"):
        RBM.from_tensors(cfg, {**tensors, "hidden_bias": tensors["hidden_bias"].double()})
    with pytest.raises(ModelError, match="NaN"):
        RBM.from_tensors(cfg, {**tensors, "visible_bias": torch.full((10,), float("nan"))})


def test_bad_configs_and_data():
    with pytest.raises(UsageError, match="n_hidden"):
        RBMConfig(n_hidden=0)
    with pytest.raises(UsageError, match="learning rate"):
        RBMConfig(learning_rate=0.0)
    with pytest.raises(UsageError, match="final_momentum"):
        RBMConfig(final_momentum=1.0)
    with pytest.raises(UsageError, match="sparsity target"):
        RBMConfig(sparsity_target=0.0)
    with pytest.raises(UsageError, match="visible units"):
        RBMConfig(visible="relu")  # type: ignore[arg-type]
    cfg = RBMConfig(n_visible=4, n_hidden=2, epochs=1)
    with pytest.raises(UsageError, match=r"\(N >= 1, 4\)"):
        train_rbm(torch.zeros(10, 5), cfg)
    with pytest.raises(UsageError, match="NaN"):
        train_rbm(torch.full((10, 4), float("nan")), cfg)
    with pytest.raises(UsageError, match=r"\[0, 1\]"):
        train_rbm(torch.full((10, 4), 2.0), RBMConfig(n_visible=4, n_hidden=2, visible="bernoulli"))
    with pytest.raises(UsageError, match="diverged"):
        train_rbm(
            _low_rank(200, 16, 2, seed=0) * 100,
            RBMConfig(n_visible=16, n_hidden=8, epochs=3, learning_rate=1e3),
        )


def test_progress_and_epoch_callback(capsys):
    seen: list[tuple[int, float]] = []
    _, errors = train_rbm(
        _low_rank(100, 8, 2, seed=1),
        RBMConfig(n_visible=8, n_hidden=4, epochs=4),
        progress=True,
        on_epoch=lambda e, err: seen.append((e, err)),
    )
    assert seen == list(enumerate(errors))
    assert "recon=" in capsys.readouterr().err


# --- Thesis chapter 3: whitened natural-image patches give localized, oriented edge filters ---

PATCH = 16
IMAGES = (
    "camera",
    "astronaut",
    "coffee",
    "chelsea",
    "rocket",
    "brick",
    "grass",
    "gravel",
    "moon",
    "clock",
    "coins",
)


def _patches(n: int, seed: int) -> np.ndarray:
    """``n`` random 16x16 grayscale patches, each centred, scaled to unit overall std."""
    images = []
    for name in IMAGES:
        image = getattr(skimage.data, name)()
        if image.ndim == 3:
            image = skimage.color.rgb2gray(image[..., :3]) * 255.0
        images.append(np.asarray(image, dtype=np.float32))
    rng = np.random.default_rng(seed)
    out = np.empty((n, PATCH * PATCH), dtype=np.float32)
    for i in range(n):
        image = images[rng.integers(len(images))]
        y = rng.integers(image.shape[0] - PATCH)
        x = rng.integers(image.shape[1] - PATCH)
        out[i] = image[y : y + PATCH, x : x + PATCH].ravel()
    out -= out.mean(axis=1, keepdims=True)
    return out / out.std()


def filter_statistics(weights: np.ndarray, shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """Per filter (column): energy concentration and orientation anisotropy.

    * concentration: the share of the filter's energy Σw² held by its 25% largest-|w| pixels
      (0.25 for a flat filter, about 0.72 for white noise, 1 for a filter on a quarter of the
      patch or less);
    * anisotropy: (λ1 - λ2) / (λ1 + λ2) of the orientation tensor Σ_k P(k) k kᵀ / |k|² of the
      filter's 2-D power spectrum P without DC (0 for isotropic noise, 1 for a pure grating).
    """
    filters = weights.T.reshape(-1, *shape).astype(np.float64)
    energy = (filters**2).reshape(len(filters), -1)
    top = np.sort(energy, axis=1)[:, ::-1][:, : energy.shape[1] // 4].sum(axis=1)
    concentration = top / energy.sum(axis=1)
    power = np.abs(np.fft.fft2(filters)) ** 2
    power[:, 0, 0] = 0.0
    ky, kx = np.meshgrid(np.fft.fftfreq(shape[0]), np.fft.fftfreq(shape[1]), indexing="ij")
    k2 = kx**2 + ky**2
    k2[0, 0] = 1.0
    txx = (power * kx**2 / k2).sum(axis=(1, 2))
    tyy = (power * ky**2 / k2).sum(axis=(1, 2))
    txy = (power * kx * ky / k2).sum(axis=(1, 2))
    trace = txx + tyy
    spread = np.sqrt(np.maximum((txx - tyy) ** 2 / 4 + txy**2, 0.0))
    return concentration, 2 * spread / trace


CONCENTRATED, ORIENTED = 0.80, 0.30  # white noise: 99.9th percentiles about 0.78 and 0.21


def _edge_like(weights: np.ndarray) -> np.ndarray:
    concentration, anisotropy = filter_statistics(weights, (PATCH, PATCH))
    return (concentration > CONCENTRATED) & (anisotropy > ORIENTED)


def test_statistics_tell_edges_from_noise():
    y, x = np.mgrid[:PATCH, :PATCH].astype(np.float64)
    gabor = np.exp(-((x - 8) ** 2 + (y - 6) ** 2) / (2 * 2.0**2)) * np.cos(
        0.9 * (x * 0.8 + y * 0.6)
    )
    noise = np.random.default_rng(0).normal(size=(PATCH * PATCH, 500))
    assert _edge_like(gabor.reshape(-1, 1)).all()
    assert _edge_like(noise).mean() < 0.01


CHAPTER3 = RBMConfig(
    n_visible=PATCH * PATCH,
    n_hidden=64,
    epochs=50,
    learning_rate=0.1,
    initial_hidden_bias=-4.0,
    sparsity_target=0.02,
    sparsity_cost=0.02,
    seed=0,
)


def _train_chapter3(out: str) -> None:
    """Train the chapter-3 RBM and save weights, errors and mean activation to ``out`` (.npz)."""
    patches = _patches(20_000, seed=0)
    whitened = ZCA.fit(patches, epsilon=0.1).transform(patches)
    whitened /= whitened.std()
    model, errors = train_rbm(torch.from_numpy(whitened), CHAPTER3)
    activation = model.hidden_probabilities(torch.from_numpy(whitened[:2000])).mean()
    np.savez(
        out,
        weights=model.weights.numpy(),
        errors=np.asarray(errors),
        activation=np.asarray(float(activation)),
    )


@pytest.mark.slow
def test_chapter3_whitened_patches_give_localized_oriented_filters(tmp_path):
    """Thesis §3.4 / fig. 3.16-3.18: a Gaussian-Bernoulli RBM on ZCA-whitened 16x16 patches.

    Protocol of fig. 3.18 (right) shrunk to a few seconds: 20 000 patches (not 100 000),
    64 hidden units, 50 epochs (not 300), so the learning rate is 0.1 rather than 0.02;
    minibatch 100, momentum 0.5 -> 0.9, weight decay 0.0002, p = 0.02, λ = 0.02, hidden
    biases starting at -4 (§3.4.9).

    The training runs in a child process with one BLAS/OpenMP thread: its 10 000 small
    minibatch GEMMs are as fast on one core, and two OpenMP threads on a machine shared with
    other jobs stall at every barrier (measured here: 4 s alone, up to 280 s under load).
    """
    out = tmp_path / "chapter3.npz"
    env = {
        **os.environ,
        "OMP_NUM_THREADS": "1",
        "MKL_NUM_THREADS": "1",
        "PYTHONPATH": os.pathsep.join([str(REPO), str(REPO / "tests"), str(HERE)]),
    }
    code = "import sys, test_rbm; test_rbm._train_chapter3(sys.argv[1])"
    subprocess.run([sys.executable, "-c", code, str(out)], env=env, check=True, timeout=600)
    with np.load(out, allow_pickle=False) as saved:
        learned, errors, activation = saved["weights"], saved["errors"], float(saved["activation"])
    assert errors.shape == (CHAPTER3.epochs,)
    assert errors[-1] < 0.95 * errors[0]
    initial = torch.randn(
        CHAPTER3.n_visible, CHAPTER3.n_hidden, generator=torch.Generator().manual_seed(0)
    ).numpy()
    assert _edge_like(learned).mean() > 0.6  # most filters are localized, oriented edges
    assert _edge_like(initial).mean() < 0.02  # the random start (same seed) is not
    assert activation < 0.1  # sparse code
