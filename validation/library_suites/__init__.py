"""Runners that measure the Modelica front end against two suites nobody here wrote.

- :mod:`.msl`: the 40 examples of the Modelica Standard Library 4.0.0 with the Modelica
  Association's reference results, compared in csv-compare's tube (:mod:`.tube`);
- :mod:`.compliance`: the Modelica Association's compliance suite, each test built on its own.

The libraries come as tarballs in the shared folder (:mod:`.libraries`); every build, simulation
and crash runs in a child process with a time limit (:mod:`.isolation`), so one model that hangs
or kills its process is that model's result, never the end of the run.
"""
