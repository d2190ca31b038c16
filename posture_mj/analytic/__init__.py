"""The papers' own equations of motion, written out as the papers print them.

These modules are the independent reference the MJCF models are validated against
(``tests/``) and the hand-derived peers the benchmarks compare with.  They are not used by the
engine.
"""
