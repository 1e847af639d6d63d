"""The per-frame place classifier of Hasasneh (2012): tiny images, DBN, softmax."""

#: The largest seed of all training (numpy's range, and the command line's).
MAX_SEED = 2**32 - 1

#: The most CD epochs per layer ``train`` and ``evaluate`` accept.
MAX_EPOCHS = 100_000
