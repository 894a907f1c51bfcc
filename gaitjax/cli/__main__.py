"""``python -m gaitjax.cli``: the same as the ``gaitjax`` command."""

import sys

from . import main

sys.exit(main())
