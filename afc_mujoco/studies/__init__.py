"""Studies built on :func:`afc_mujoco.simulation.simulate`: they run scenarios, never reach into the loop.

=============  ==============================================================
``sweep``      one scenario, many cases (a grid, Monte Carlo, or both)
``identify``   seed ch. 4: a 3-3-2 network identifies the rig, BP vs PSO
``optimise``   NSGA-II over the gains of one run (the MOGA study)
=============  ==============================================================

Each is a package of ``config`` (the study file: its pydantic model, loading
and validation), ``run`` (executing it), ``report`` (tables, figures, the
files it writes) and ``cli`` (its ``afc-mujoco`` subcommand).  What they share
lives once: :mod:`.executors` (where cases run), :mod:`.common` (reading a
study file, errors, options, manifests) and :mod:`afc_mujoco.fileio`.
"""
