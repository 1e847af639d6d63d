"""The thesis's Tables 5.1-5.2 on MCAP logs: now ``streamplace evaluate``.

The protocol (train on each lab's and condition's first run, test on the other runs,
Hasasneh 2012 §5.2.2 after Ullah et al. 2008) moved into the package
(:mod:`streamplace.evaluate`), with the filter rows, the figures, the saved report and the
cache. This script is a thin call of that command, kept for old command lines:

    python tools/eval_tables.py LOGS_OR_FOLDERS... -o REPORT_DIR [--features all] [--epochs 300,100]

takes exactly the options of ``streamplace evaluate`` (``--help`` lists them). The DBN's
features are now learned from the training run only by default; ``--features all`` is the
old default (the thesis's: every run's images, unlabelled), reported as transductive.
"""

from __future__ import annotations

import sys

from streamplace.cli import main

if __name__ == "__main__":
    main(["evaluate", *sys.argv[1:]], prog_name="eval_tables.py")
