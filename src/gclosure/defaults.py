"""Defaults that the command line, the pipeline and the tier-2 settings share, in a module that
imports nothing: ``gclosure verify`` and ``--help`` read them without loading tier 2 or a solver.
"""

#: cells the certified filter examines per mode class before calling it undetermined
BUDGET = 60
