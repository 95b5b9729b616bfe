"""MultiClassBalancingEnsemble's parameters are validated as scikit-learn's are (declared data)."""

from __future__ import annotations

import numpy as np
import pytest
from sklearn.linear_model import LogisticRegression
from sklearn.svm import SVC
from sklearn.utils._param_validation import InvalidParameterError

from laneintent.models.ensemble import MultiClassBalancingEnsemble


def _data() -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(0)
    y = np.repeat([0, 1, 2], [12, 40, 10])
    return rng.standard_normal((len(y), 3)) + y[:, None], y


@pytest.mark.parametrize(("params", "message"), [
    ({"n_estimators": 0}, r"'n_estimators' parameter .* must be an int in the range \[1, inf\)"),
    ({"n_estimators": 1.5}, r"'n_estimators' parameter .* Got 1\.5 instead"),
    ({"estimator": SVC()},  # no predict_proba without probability=True
     r"'estimator' parameter .* must be an object implementing 'fit' and 'predict_proba' "
     r"or None"),
    ({"estimator": "svm"}, r"'estimator' parameter .* Got 'svm' instead"),
    ({"random_state": "0"}, r"'random_state' parameter .* must be an int in the range "
                            r"\[0, 4294967295\], an instance of 'numpy.random.mtrand"
                            r".RandomState' or None"),
    ({"random_state": -1}, r"'random_state' parameter .* Got -1 instead"),
    ({"n_jobs": 2.0}, r"'n_jobs' parameter .* must be None or an instance of 'int'"),
    ({"verbose": "yes"}, r"'verbose' parameter .* Got 'yes' instead"),
])
def test_bad_parameters_raise_invalid_parameter_error_at_fit(params: dict,
                                                             message: str) -> None:
    model = MultiClassBalancingEnsemble(LogisticRegression(), n_estimators=2).set_params(**params)
    with pytest.raises(InvalidParameterError, match=message):
        model.fit(*_data())
    # InvalidParameterError is a ValueError and a TypeError, as for scikit-learn's estimators.
    assert issubclass(InvalidParameterError, ValueError)
    assert issubclass(InvalidParameterError, TypeError)


@pytest.mark.parametrize("params", [
    {}, {"estimator": None, "n_estimators": 1}, {"random_state": np.random.RandomState(3)},
    {"random_state": np.int64(7), "n_jobs": -1, "verbose": False}, {"n_estimators": np.int32(3)},
])
def test_valid_parameters_are_accepted(params: dict) -> None:
    model = MultiClassBalancingEnsemble(LogisticRegression(), n_estimators=2).set_params(**params)
    model.fit(*_data())
    assert len(model.estimators_) == model.n_estimators


def test_constraints_cover_exactly_the_constructor_parameters() -> None:
    constraints = MultiClassBalancingEnsemble._parameter_constraints
    assert set(constraints) == set(MultiClassBalancingEnsemble().get_params(deep=False))
