"""Tables from the standards the package checks against (shipped as package data).

- ``iso2631_wk.csv``: ISO 2631-1:1997 Wk weighting magnitudes (used by the tests
  of :mod:`afc_mujoco.metrics`).
- ``iso8608_classes.csv``: ISO 8608 road classes A-H, Gd(n0) [m^3] (used by the
  ``iso8608`` road of :mod:`afc_mujoco.roads`).

Resolve the folder with :func:`afc_mujoco.assets.data_dir`.
"""
