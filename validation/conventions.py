"""The plant's configurations and the equivalence tolerances, in a module that loads nothing.

The command line shows them in ``--help``; importing :mod:`validation.truth` (sympy) or
:mod:`validation.equivalence` (CasADi) only to print help would cost a second.
"""
CONFIGURATIONS = ("inverted", "gantry")

#: Default tube of an equivalence check (see validation.tubes): half-height ``rel`` times the
#: signal's range, at least ``abs_floor`` times its nominal magnitude (max(1, max |r|)). Two FMUs of one system, integrated at tolerance 1e-10 by different
#: integrators (embedded DOPRI5, CVode), agree to about 1e-5 of a signal's range over 3 s (see
#: validation.fmu_checks); 1e-4 leaves a margin of 10. A changed term or parameter moves signals
#: by percent.
EQUIVALENCE_TUBE_REL = 1e-4
EQUIVALENCE_TUBE_ABS_FLOOR = 1e-4
#: Linearisation invariants (eigenvalues, Markov parameters, transfer-function values) agree when
#: within this relative difference: exact and finite-difference Jacobians agree to ~1e-10.
EQUIVALENCE_INVARIANT_RTOL = 1e-6
