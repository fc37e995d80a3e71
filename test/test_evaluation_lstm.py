import sys

import numpy as np
import pytest
from evaluation_synthetic import synthetic_frames

from cpt_predictor.evaluation.lstm import LstmModel, TorchMissingError, require_torch, window_inputs


def test_missing_torch_gives_install_instructions(monkeypatch):
    monkeypatch.setitem(sys.modules, "torch", None)  # makes `import torch` raise ImportError
    with pytest.raises(TorchMissingError, match=r"pip install torch==2\.13\.0"):
        require_torch()
    from cpt_predictor.evaluation.models import ModelNotAvailableError, resolve_models

    with pytest.raises(ModelNotAvailableError, match="PyTorch"):
        resolve_models(["lstm"])


def test_window_inputs_stack_the_four_channels():
    fs = synthetic_frames(n_pairs=3, seed=0)
    x = window_inputs(fs)
    assert x.shape == (len(fs), fs.window, 4)
    np.testing.assert_array_equal(x[..., 2], fs.s_I)
    fs.v_I[0, 3] = np.inf
    with pytest.raises(ValueError, match="'v_I'"):
        window_inputs(fs)


def test_lstm_is_deterministic_learns_and_restores_threads():
    torch = pytest.importorskip("torch")
    train = synthetic_frames(n_pairs=16, seed=4, label_noise_s=0.0)
    test = synthetic_frames(n_pairs=8, seed=5, label_noise_s=0.0)
    threads = torch.get_num_threads()
    kw = dict(max_epochs=25, patience=25)
    a = LstmModel(seed=3, **kw).fit(train)
    assert torch.get_num_threads() == threads
    pa = a.predict_proba(test)
    pb = LstmModel(seed=3, **kw).fit(train).predict_proba(test)
    np.testing.assert_array_equal(pa, pb)  # the same seeded fit twice in one process: bit-identical here
    assert pa.shape == (len(test),) and np.all((pa >= 0) & (pa <= 1))
    pc = LstmModel(seed=4, **kw).fit(train).predict_proba(test)
    assert not np.array_equal(pa, pc)
    # separable data: clearly better than predicting the majority class everywhere
    base = max(test.label_pass.mean(), 1 - test.label_pass.mean())
    assert np.mean((pa > 0.5) == test.label_pass) > base
    assert 1 <= a.epochs_ <= 25 and np.isfinite(a.best_val_loss_)


def test_lstm_predict_before_fit_and_bad_hyperparameters():
    with pytest.raises(RuntimeError, match="before fit"):
        LstmModel().predict_proba(synthetic_frames(n_pairs=2))
    with pytest.raises(ValueError, match="dropout"):
        LstmModel(dropout=1.0)
