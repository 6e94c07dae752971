"""Intelligent components that controllers compose (numpy only, no MuJoCo, no wiring).

``neural``   one-hidden-layer perceptrons (bipolar sigmoid), Jacobian, back-propagation, files
``lm``       on-line adaptive Levenberg–Marquardt for a single-output network (seed ch. 7)
``pso``      particle swarm optimisation (seed ch. 4)
``shaping``  ZV / ZVD / ZVDD input shapers and a streaming shaper (seed ch. 6)
``fuzzy``    Mamdani FL controller, 7x7 Gaussian rule base, COG (seed ch. 2)
``adaptive_fuzzy``  Wang/Takagi-Sugeno adaptive fuzzy system, on-line back-propagation (seed ch. 5)
"""

from .adaptive_fuzzy import PYTHON_MAX_RULES, AdaptiveFuzzy
from .fuzzy import DEFAULT_WIDTH, LABELS, RULE_TABLE, MamdaniFuzzy, gaussmf
from .lm import OnlineLM, dense_lm_step, sherman_morrison_step, woodbury_step
from .neural import MLP, WEIGHTS_FORMAT, BackProp, Normaliser, batch_loss, bipolar_sigmoid, train_bp
from .pso import PSO_DEFAULTS, minimise
from .shaping import SHAPER_KINDS, Shaper, convolve, residual_vibration, shaper

__all__ = [
    # neural
    "MLP", "Normaliser", "BackProp", "train_bp", "batch_loss", "bipolar_sigmoid", "WEIGHTS_FORMAT",
    # lm
    "OnlineLM", "sherman_morrison_step", "woodbury_step", "dense_lm_step",
    # pso
    "minimise", "PSO_DEFAULTS",
    # shaping
    "shaper", "convolve", "residual_vibration", "Shaper", "SHAPER_KINDS",
    # fuzzy
    "MamdaniFuzzy", "RULE_TABLE", "LABELS", "DEFAULT_WIDTH", "gaussmf",
    # adaptive_fuzzy
    "AdaptiveFuzzy", "PYTHON_MAX_RULES",
]
