"""Our scikit-learn estimators follow its conventions (issue 32): scikit-learn's own checks,
with each check that cannot apply marked and said why."""

from __future__ import annotations

import numpy as np
import pytest
from sklearn.utils.estimator_checks import parametrize_with_checks

from prepare.features import FeatureSpec
from prepare.train import TimeDelayEmbedding
from prepare.train._pipeline import FoldOversampler, SubsampledSVC

SPEC = FeatureSpec.full(clock_ns=20_000_000, history=4, lookahead=0, lags=[0, 2], kinematic=False)

# The embedding reads the tick clock's 36 signals (fit refuses any other width): these
# checks fit it on their own small arrays (1 to 10 columns), so they cannot apply.
NOT_36 = "the check fits on arrays without the 36 signals a FeatureSpec reads"
EMBEDDING_WAIVERS = dict.fromkeys(
    [
        "check_fit_score_takes_y",
        "check_estimators_overwrite_params",
        "check_dont_overwrite_parameters",
        "check_estimators_fit_returns_self",
        "check_readonly_memmap_input",
        "check_n_features_in_after_fitting",
        "check_positive_only_tag_during_fit",
        "check_estimators_dtypes",
        "check_complex_data",
        "check_dtype_object",
        "check_estimators_empty_data_messages",
        "check_pipeline_consistency",
        "check_estimators_nan_inf",
        "check_estimator_sparse_tag",
        "check_estimator_sparse_array",
        "check_estimator_sparse_matrix",
        "check_estimators_pickle",
        "check_f_contiguous_array_estimator",
        "check_transformer_data_not_an_array",
        "check_transformer_general",
        "check_transformer_preserve_dtypes",
        "check_methods_sample_order_invariance",
        "check_methods_subset_invariance",
        "check_fit2d_1sample",
        "check_fit2d_1feature",
        "check_dict_unchanged",
        "check_fit_idempotent",
        "check_fit_check_is_fitted",
        "check_n_features_in",
        "check_fit2d_predict1d",
    ],
    NOT_36,
)
SVC_WAIVERS = {
    "check_sample_weight_equivalence_on_dense_data": "it fits on a random subsample of the "
    "majority rows: a row given twice is not the same row weighted 2",
}


def _expected(estimator) -> dict[str, str]:
    if isinstance(estimator, TimeDelayEmbedding):
        return EMBEDDING_WAIVERS
    return SVC_WAIVERS if isinstance(estimator, SubsampledSVC) else {}


@pytest.mark.slow  # 150 checks, 13 s: in ./dev test, not in ./dev check
@parametrize_with_checks(
    [
        TimeDelayEmbedding(SPEC),
        SubsampledSVC(max_rows=50, random_state=0),
        FoldOversampler(random_state=0),
    ],
    expected_failed_checks=_expected,
)
def test_scikit_learn_checks(estimator, check):
    check(estimator)


def test_the_embedding_checks_its_spec_in_fit_not_later():
    with pytest.raises(ValueError, match="needs a spec"):
        TimeDelayEmbedding().fit(np.zeros((10, 36)))
    spec = SPEC
    with pytest.raises(ValueError, match=r"expected \(T, 36\)"):
        TimeDelayEmbedding(spec).fit(np.zeros((10, 5)))
    from sklearn.exceptions import NotFittedError

    with pytest.raises(NotFittedError):
        TimeDelayEmbedding(spec).transform(np.zeros((10, 36)))


def test_the_subsampled_svc_passes_on_sample_weights():
    rng = np.random.default_rng(0)
    X = rng.normal(size=(80, 3))
    y = (X[:, 0] > 0.8).astype(int)
    plain = SubsampledSVC(max_rows=40, random_state=0).fit(X, y)
    weighted = SubsampledSVC(max_rows=40, random_state=0).fit(
        X, y, sample_weight=np.where(y == 1, 50.0, 1.0)
    )
    assert not np.array_equal(plain.dual_coef_, weighted.dual_coef_)
