"""Fleet scale: many rotors' bags analysed on Dask distributed, trends across runs, sweeps.

- :mod:`grstab.fleet.runs`: the bags under some directories through the monitor pipeline, one
  Dask task per bag, a summary row each, re-runs skipping what is done (``grstab fleet``);
- :mod:`grstab.fleet.trend`: per rotor, the identified deviations and margins against run time,
  fitted trends with their uncertainty and the forecast of the thresholds; tables and figure;
- :mod:`grstab.fleet.sweep`: ``grstab map`` and the Monte-Carlo margin study on the same engine;
- :mod:`grstab.fleet.generate`: a simulated fleet of bags (the benchmark's and the tests'), no DDS.

The only part of grstab that imports Dask (``distributed``), and only where it is used. See docs/fleet.md.
"""
