"""Kept for compatibility: the keyboard JOG now lives in :mod:`robin_pin.ui` (keys, status,
session, terminal). This module re-exports its public names, so that
``from robin_pin import keyboard as kb`` and ``from robin_pin.keyboard import ...`` go on
working. New code imports from :mod:`robin_pin.ui`; a test that patches a name patches it in
the submodule that uses it (e.g. ``robin_pin.ui.terminal.TICK``), not here.
"""

from robin_pin.ui import *  # noqa: F403 - the compatibility names, as robin_pin.ui exports them
from robin_pin.ui import __all__  # noqa: F401
