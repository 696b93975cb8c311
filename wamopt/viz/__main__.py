"""``python -m wamopt.viz view RESULT_DIR ...``: the ``wamopt`` command itself, so parsing,
messages and exit codes are those of ``wamopt view``."""

import sys

from wamopt.cli import main

sys.exit(main())
