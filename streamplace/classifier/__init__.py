"""The per-frame place classifier of Hasasneh (2012): tiny images, DBN, softmax."""

#: The largest seed of all training (numpy's range, and the command line's).
MAX_SEED = 2**32 - 1

#: The most CD epochs per layer ``train`` and ``evaluate`` accept.
MAX_EPOCHS = 100_000

#: The most weights a DBN stack may have (1 GiB of float32; training holds several times
#: that): ``train``, ``evaluate`` and the library refuse a larger one before reading a log.
MAX_WEIGHTS = 2**28
