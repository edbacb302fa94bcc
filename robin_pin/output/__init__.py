"""Writing results safely: file-safe names, paths checked before a run, atomic writes.

A program checks every output path when it starts (:func:`check_targets`), so a run is
never lost to an unwritable folder at its end; every file is written to a temporary file in
the same folder and renamed over the target (:func:`atomic_open`, :func:`atomic_path`,
:func:`write_atomic`), so a reader never sees half a file, a symlink planted at the target
is replaced, not followed, and an earlier result is overwritten only with ``force``. A
program writing several files writes each one it can (:class:`Batch`) before it reports
the ones it could not.

CSV results share one shape, a header row then the rows (:func:`write_rows`).

The programs (:mod:`robin_pin.programs`, run by ``robin-pin`` and ``scripts/``) share the
rest: a user error is one line ``program: error: <message>`` on stderr and exit status 2
(:class:`ProgramParser`, :func:`user_errors`, :func:`number_flag`, :func:`folder_exists`),
a bug still shows its traceback. Ctrl-C, SIGTERM and SIGHUP end a program the same way
(:func:`ending_signals`): a KeyboardInterrupt, after which it keeps what it ran and says so
in one line, exit status 130 (:func:`interrupted`); no temporary file is left behind,
whenever the interrupt comes (temporary files are made and removed with these signals held
back).

Read top-down, one concept per module (every public name is importable from this package):

- :mod:`~robin_pin.output.files`: safe names, output paths checked, atomic writes,
  :class:`Batch`;
- :mod:`~robin_pin.output.command_line`: the programs' one-line errors, argument parser and
  interrupt message;
- :mod:`~robin_pin.output.signals`: Ctrl-C, SIGTERM and SIGHUP, held back or turned into a
  KeyboardInterrupt.
"""

from robin_pin.output.command_line import (
    INTERRUPTED,
    ProgramParser,
    error_line,
    fail,
    interrupted,
    number_flag,
    printable,
    user_errors,
)
from robin_pin.output.files import (
    MAX_STEM,
    NAME_MAX,
    Batch,
    atomic_open,
    atomic_path,
    check_folder,
    check_target,
    check_targets,
    folder_exists,
    safe_name,
    unique_names,
    write_atomic,
    write_rows,
)
from robin_pin.output.signals import (
    ENDING_SIGNALS,
    SWALLOWED_AFTER,
    ending_signals,
    interrupt_taken,
)

__all__ = [
    "ENDING_SIGNALS",
    "INTERRUPTED",
    "MAX_STEM",
    "NAME_MAX",
    "SWALLOWED_AFTER",
    "Batch",
    "ProgramParser",
    "atomic_open",
    "atomic_path",
    "check_folder",
    "check_target",
    "check_targets",
    "ending_signals",
    "error_line",
    "fail",
    "folder_exists",
    "interrupt_taken",
    "interrupted",
    "number_flag",
    "printable",
    "safe_name",
    "unique_names",
    "user_errors",
    "write_atomic",
    "write_rows",
]
