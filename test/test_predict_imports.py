"""``predict``'s fixed costs (issue 20): what its process imports; the numpy log_expit that keeps scipy.special out."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
from scipy.special import log_expit as scipy_log_expit

from cpt_predictor.model.route import log_expit


def test_log_expit_is_scipys_bit_for_bit():
    rng = np.random.default_rng(7)
    edges = [0.0, -0.0, np.inf, -np.inf, np.nan, 1e-300, -1e-300, 709.0, 710.0, -745.0, -746.0]
    z = np.concatenate([rng.normal(0.0, s, 20_000) for s in (0.1, 1.0, 10.0, 100.0, 800.0)] + [np.array(edges)])
    ours, theirs = log_expit(z), scipy_log_expit(z)
    assert ours.tobytes() == theirs.tobytes()
    assert log_expit(z[:3]).tobytes() == theirs[:3].tobytes()  # short arrays too (no SIMD-tail difference)


def test_the_predict_modules_import_neither_scipy_optimize_nor_special_nor_numba():
    # numba (~0.5 s) is imported where a pair is solved: by predict --workers N's workers, not by its parent
    code = ("import sys\n"
            "import cpt_predictor.cli, cpt_predictor.commands.predict\n"
            "from cpt_predictor.data.tracks import read_tracks\n"
            "from cpt_predictor.model.model_file import load_model\n"
            "from cpt_predictor.online.offline import predict_tracks, write_predictions_csv\n"
            "from cpt_predictor.scene.scene import Scene\n"
            "from cpt_predictor.pair.pair_model import predict_from_inputs\n"
            "from cpt_predictor.online.warm_starts import SolverMemory, SolverStats\n"
            "print(sorted(m for m in sys.modules if m.startswith(('scipy.optimize', 'scipy.special', 'numba'))))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=120)
    assert out.stdout.strip() == "[]", out.stdout
