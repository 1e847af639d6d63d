"""The per-frame place classifier of Hasasneh (2012): tiny images, DBN, softmax.

Who does what in training one, from the command down (each calls the next):

- :mod:`.training`: the library of ``streamplace train`` and ``streamplace filters``.
  :func:`~.training.train_model` checks the outputs, reads the logs, refuses a training
  set of fewer than two rooms, runs the protocol and writes the model file;
  :func:`~.training.draw_filters` draws the first layer's weights (figures 4.13-4.14).
- :mod:`.trainingset`: the logs (or a robot's own recordings) read into a
  :class:`~.trainingset.TrainingSet`, the tiny image (§3.2) and room of each labelled
  frame, every frame checked as it is read. Nothing is fitted there.
- :mod:`.fitting`: the training protocol on a training set,
  :func:`~.fitting.fit_calibrated`: frames held out, :func:`~.fitting.fit_model` on the
  rest (the DBN pretrained greedily, §5.4; the softmax on its frozen codes, eq. 2.27; the
  whole stack fine-tuned, §2.4.6; each λ chosen on the held-out frames), the Bayes filter
  calibrated on them (:mod:`.calibrate`), and the refit on every frame.
- :mod:`.finetune`: one fine-tuning run of the whole stack by backpropagation,
  :func:`~.finetune.fine_tune`, ended by early stopping or after a given epoch count.
- :func:`.model.fit_place_model`: the thesis's own fit and nothing more (the DBN, then the
  softmax on its codes, §5.4: no held-out frames, no choice, no fine-tuning, no
  calibration), for a DBN trained without labels (``evaluate``'s shared DBN of a lab) and
  for small models in tests; :func:`.model.fit_head` is its second step alone.

Below them: :mod:`.dbn` and :mod:`.rbm` (the greedy pretraining, §3.4), :mod:`.softmax`,
:mod:`.augment` (the variation of fine-tuning's frames), :mod:`.configs` (every setting,
with its ranges), :mod:`.model` and :mod:`.modelfile` (the model and its file).
"""

#: The largest seed of all training (numpy's range, and the command line's).
MAX_SEED = 2**32 - 1

#: The most CD epochs per layer ``train`` and ``evaluate`` accept.
MAX_EPOCHS = 100_000

#: The most weights a DBN stack may have (1 GiB of float32; training holds several times
#: that): ``train``, ``evaluate`` and the library refuse a larger one before reading a log.
MAX_WEIGHTS = 2**28
