"""The command-line programs, each a module with ``main(argv=None, *, prog) -> int``:
``jog`` (the JOG demo), ``weld`` (weld inspection) and ``clearance`` (the 3D clearance
report). ``robin-pin jog|weld|clearance`` runs them (robin_pin.__main__), and so do their
thin wrappers ``scripts/jog_demo.py``, ``scripts/inspect_weld.py`` and
``scripts/clearance_report.py`` under those names."""
