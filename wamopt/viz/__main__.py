"""``python -m wamopt.viz view RESULT_DIR ...`` (same as ``wamopt view``)."""

import sys

from wamopt.viz.cli import main

sys.exit(main())
