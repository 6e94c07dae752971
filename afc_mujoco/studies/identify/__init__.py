"""``afc-mujoco identify``: seed ch. 4 -- a 3-3-2 network identifies the quarter-car rig,
trained by back-propagation with momentum (eq. 2) and by particle swarm optimisation
(eqs. 3-6), compared at equal numbers of loss evaluations over several seeds.

    afc-mujoco identify scenarios/studies/ch4_identify_utm_rig_150kg.toml [--out DIR] [--set KEY=VALUE]

The model.  The seed's network has inputs "road profile, sprung mass acceleration and
suspension deflection" and outputs "sprung mass acceleration and suspension deflection"
but prints no lags; an output cannot be its own input at the same instant, so we read it
as a one-step-ahead NARX predictor (series-parallel: measured signals in, the prediction
one sample ahead out)::

    x_k = [z_r(k-1), body_acc(k-1), susp_defl(k-1)]     measured, noisy  [m, m/s², m]
    y_k = [body_acc(k), susp_defl(k)]                    measured, noisy  [m/s², m]
    ŷ_k = MLP(x_k)     3-3-2: bipolar-sigmoid hidden layer, linear outputs (intelligent.neural)

20 weights (3·3 + 3 + 3·2 + 2), the seed's "dimensions = 20".  Inputs and outputs are
normalised to [-1, 1] from the training data's range widened by ``network.range_margin``.
The trained model is also run *free* (parallel model: its own predictions fed back in
place of the measured body_acc and susp_defl, the measured road kept) on the held-out part.

The data.  Each ``[[data.roads]]`` entry names a scenario (a passive rig like the
chapter's: utm_rig with m_s 150 kg, m_u 35 kg), which is simulated; its body_acc,
susp_defl and z_r columns are sampled every ``data.sample_time`` (the DAQ rate) and get
independent Gaussian sensor noise of the stated standard deviations (``[noise]``), drawn
from ``default_rng([study.seed, road index])``.  Pairs never straddle two roads.  Per road
the first ``1 - test_fraction`` of the pairs train, the rest is held out; a road with
``test_only = true`` is held out whole.

Training.  Loss E = 1/(2p) Σ (ŷ - y)² in normalised units over the p training pairs
(eq. 1 as a mean).  A *loss evaluation* is one pass of one weight vector over the
training data; it is the unit of the budget ``training.evaluations`` every method gets:

``bp``      full-batch back-propagation with momentum (eq. 2): one evaluation (loss +
            gradient) per epoch; initial weights from ``default_rng([seed, 1])``
``pso``     global-best PSO (intelligent.pso, the seed's 50 particles, c1 = c2 = 1.25,
            w = 0.35) over the 20 weights in [-bound, bound]: n_particles evaluations
            per iteration (the initial swarm included); ``default_rng([seed, 2])``
``pso_bp``  the chapter's pseudo-code read as "BP with PSO": PSO for ``pso_bp_split`` of
            the budget (the same stream as ``pso``), then BP from its best weights

Each curve is the best loss found so far (a trainer keeps its best weights).  The
comparison is made at the budgets ``training.budgets`` (equal evaluations: the fair one),
at equal iterations (BP epochs vs PSO iterations: what "converges faster" may mean in
the chapter, PSO then spends n_particles times the work), and as the evaluations and
wall time to first reach the loss every method reaches at the end.  The verdicts are
strings computed from the medians over ``training.seeds``; whichever way they fall.

Outputs (folder ``--out``, default ``runs/<study name>/``), each written atomically once
everything has run: ``model_<method>.json`` (MLP.save; the first seed), ``metrics.json``,
``report.md``, ``training_curves.csv/.png``, ``dataset.csv``, ``predictions.csv``,
``identification.png`` (seed Figs. 6-9: actual vs identified, one-step-ahead),
``identification_free_run.png``, ``manifest.json``.

Modules: :mod:`.config` (the study file), :mod:`.data` (recording and pairs),
:mod:`.run` (training, comparison, held-out errors), :mod:`.report` (the files
above), :mod:`.cli` (the subcommand).
"""

from __future__ import annotations

from .cli import add_cli, cli_main
from .config import INPUTS, METHODS, OUTPUTS, UNITS, IdentifyStudy, load_identify_study, study_hash
from .data import Dataset, RoadData, build_dataset, lagged, record_dataset, road_pairs
from .report import write_identify_outputs
from .run import (Curve, IdentifyResult, best_within, bp_curve, compare, free_run, held_out, pso_bp_curve,
                  pso_curve, run_identify, train_all, verdict)

__all__ = ["IdentifyStudy", "load_identify_study", "study_hash", "RoadData", "record_dataset", "lagged",
           "road_pairs", "Dataset", "build_dataset", "Curve", "bp_curve", "pso_curve", "pso_bp_curve",
           "best_within", "train_all", "verdict", "compare", "free_run", "held_out", "IdentifyResult",
           "run_identify", "write_identify_outputs", "add_cli", "cli_main", "INPUTS", "OUTPUTS", "UNITS",
           "METHODS"]
