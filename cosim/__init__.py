"""Co-simulation stage: close the loop around plant FMUs with swappable controller FMUs.

Public API
----------
- :mod:`cosim.config`: :class:`~cosim.config.SystemConfig`, :class:`~cosim.config.Component`,
  :class:`~cosim.config.Connection`, :class:`~cosim.config.Scenario` and its modifiers;
- :func:`cosim.master.simulate` / :class:`cosim.master.CoSimulation`, :func:`cosim.master.write_result`;
- :func:`cosim.ssp.read_ssp`, :func:`cosim.ssp.write_ssp`; :func:`cosim.name_map.load_name_map`;
- :func:`cosim.controllers.build_controllers` (the controller FMUs);
- ``dipc simulate`` (:mod:`cosim.commands`) and ``python -m cosim.bench``.

This stage may use ``fmu`` (the plant build and its linearisation), never validation or reports.
"""
