"""``python -m gaitjax.cli``: the same as the ``gaitjax`` command."""

from . import entry

entry()
