"""Process-wide settings, made once at the entry of a command that uses torch."""

from __future__ import annotations


def setup_torch(threads: int | None = None) -> None:
    """Flush subnormal floats to zero and, if given, fix torch's CPU thread count.

    The flush matters: on locally normalized twin logs, CD epochs of the first RBM slow
    down from 0.04 to 0.31 s (1796 frames, one thread) by epoch 250 as saturated sigmoids
    produce subnormal probabilities; with the flush they stay at 0.04 s. Results change
    only below 1.2e-38. The same seed and thread count give the same model bytes.
    """
    import torch

    torch.set_flush_denormal(True)
    if threads is not None:
        torch.set_num_threads(threads)
