"""Baseline classifiers on the same DBN codes, for the comparisons of the thesis and review.

- **SVM, degree-2 polynomial kernel**: the thesis's nonlinear check (Hasasneh 2012,
  §5.2.2.2 and Table 5.1, which used LIBSVM; scikit-learn's SVC wraps LIBSVM).
- **kNN with the L1 distance**: the review (Shkurti 2013, §5.1) argues, after Aggarwal et
  al., that L_p with p > 1 loses contrast between near and far points in high dimension,
  and recommends L1.
- **Bagging** (review §5.2, Breiman's bootstrap aggregation of decision trees) and
  **AdaBoost** (review §5.3, with decision stumps as weak learners; scikit-learn's
  multi-class SAMME).

Two more take the tiny images themselves, locally normalized (thesis §3.3.2), not the codes:
the floor any learned feature must clear. They are Torralba et al.'s tiny-image baseline
(2008), which the thesis builds its input on (§3.2):

- **pixels-1nn**: the nearest training image by the L1 distance;
- **pixels-logreg**: multinomial logistic regression (scikit-learn's, C = 1).

Each baseline gives a posterior-like score (``predict_proba``) so that the thesis's 0.55
rejection applies to it too. Every random choice is seeded from :class:`BaselineConfig`.
:func:`unfit_reason` says which cannot be fitted on a training set (a room of fewer frames
than the SVM's Platt scaling has folds, fewer frames than kNN has neighbours), so that a
caller names it instead of meeting scikit-learn's error.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
from numpy.typing import NDArray

from streamplace.classifier.features import local_normalize

if TYPE_CHECKING:
    from sklearn.preprocessing import FunctionTransformer

# Each builder imports scikit-learn itself, when a baseline is made: scikit-learn imports
# scipy.stats (about 0.9 s), which reading the baselines' names (``evaluate --help``,
# EvaluateConfig's checks) should not wait for.


@dataclass(frozen=True)
class BaselineConfig:
    """Settings of the four baselines."""

    #: SVM soft-margin C (LIBSVM's default, as the thesis used LIBSVM's defaults).
    svm_c: float = 1.0
    #: iteration cap of LIBSVM's solver (-1 = none): it bounds the time on degenerate codes.
    svm_max_iter: int = 1_000_000
    #: polynomial kernel (gamma x.y + coef0)^2; coef0 = 1 keeps the linear terms.
    svm_coef0: float = 1.0
    #: neighbours voting in kNN; 10 makes its vote a usable posterior for the rejection.
    knn_neighbors: int = 10
    #: bootstrap replicas of a full decision tree in bagging.
    bagging_estimators: int = 25
    #: boosting rounds of AdaBoost.
    adaboost_estimators: int = 100
    #: depth of AdaBoost's weak learners (1 = decision stumps, the classic weak learner).
    adaboost_depth: int = 1
    #: inverse regularization of the logistic regression on pixels (scikit-learn's default).
    logreg_c: float = 1.0
    #: L-BFGS iterations at most of that regression.
    logreg_max_iter: int = 1000
    #: seed of every random choice (bootstraps, tree splits).
    seed: int = 0


class Classifier(Protocol):
    """What the evaluation needs of a classifier: fit, then class probabilities."""

    def fit(self, x: Any, y: Any) -> Any: ...

    def predict_proba(self, x: Any) -> Any: ...


#: Folds of the SVM's Platt scaling (LIBSVM's -b 1 takes 5): every room needs a training
#: frame in each fold.
SVM_FOLDS = 5


def _svm(config: BaselineConfig) -> Classifier:
    from sklearn.calibration import CalibratedClassifierCV
    from sklearn.svm import SVC

    # Platt scaling (LIBSVM's -b 1) through CalibratedClassifierCV, as scikit-learn 1.9
    # deprecates SVC(probability=True): sigmoid fits on 5 unshuffled stratified folds, then
    # one SVC on all the data (ensemble=False), so the result is deterministic.
    svc = SVC(
        kernel="poly",
        degree=2,
        gamma="scale",
        coef0=config.svm_coef0,
        C=config.svm_c,
        max_iter=config.svm_max_iter,
        random_state=config.seed,
    )
    model: Classifier = CalibratedClassifierCV(svc, method="sigmoid", cv=SVM_FOLDS, ensemble=False)
    return model


def _knn(config: BaselineConfig) -> Classifier:
    from sklearn.neighbors import KNeighborsClassifier

    model: Classifier = KNeighborsClassifier(
        n_neighbors=config.knn_neighbors, metric="manhattan", weights="uniform"
    )
    return model


def _bagging(config: BaselineConfig) -> Classifier:
    from sklearn.ensemble import BaggingClassifier
    from sklearn.tree import DecisionTreeClassifier

    model: Classifier = BaggingClassifier(
        estimator=DecisionTreeClassifier(random_state=config.seed),
        n_estimators=config.bagging_estimators,
        random_state=config.seed,
    )
    return model


def _adaboost(config: BaselineConfig) -> Classifier:
    from sklearn.ensemble import AdaBoostClassifier
    from sklearn.tree import DecisionTreeClassifier

    model: Classifier = AdaBoostClassifier(
        estimator=DecisionTreeClassifier(max_depth=config.adaboost_depth, random_state=config.seed),
        n_estimators=config.adaboost_estimators,
        random_state=config.seed,
    )
    return model


def _normalized() -> FunctionTransformer:
    from sklearn.preprocessing import FunctionTransformer

    return FunctionTransformer(_local)


def _local(x: NDArray[np.floating]) -> NDArray[np.float32]:
    return local_normalize(np.asarray(x, dtype=np.float32))


def _pixels_1nn(config: BaselineConfig) -> Classifier:
    from sklearn.neighbors import KNeighborsClassifier
    from sklearn.pipeline import make_pipeline

    model: Classifier = make_pipeline(
        _normalized(), KNeighborsClassifier(n_neighbors=1, metric="manhattan")
    )
    return model


def _pixels_logreg(config: BaselineConfig) -> Classifier:
    from sklearn.linear_model import LogisticRegression
    from sklearn.pipeline import make_pipeline

    model: Classifier = make_pipeline(
        _normalized(), LogisticRegression(C=config.logreg_c, max_iter=config.logreg_max_iter)
    )
    return model


#: The baselines on tiny images (N, 768), 0..255, by the name the tables use.
PIXEL_BASELINES: dict[str, Callable[[BaselineConfig], Classifier]] = {
    "pixels-1nn": _pixels_1nn,
    "pixels-logreg": _pixels_logreg,
}

#: The baselines by the name the tables use.
BASELINES: dict[str, Callable[[BaselineConfig], Classifier]] = {
    "svm-poly2": _svm,
    "knn-l1": _knn,
    "bagging": _bagging,
    "adaboost": _adaboost,
}


@dataclass(frozen=True, eq=False)
class FittedBaseline:
    """A fitted baseline whose probabilities cover every class of the label set."""

    name: str
    classifier: Classifier
    classes: NDArray[np.int64]  #: the label indices the classifier saw
    n_classes: int

    def posterior(self, codes: NDArray[np.floating]) -> NDArray[np.float64]:
        """(N, n_classes) class probabilities; classes unseen in training get 0."""
        proba = np.asarray(self.classifier.predict_proba(np.asarray(codes)), dtype=np.float64)
        out = np.zeros((proba.shape[0], self.n_classes), dtype=np.float64)
        out[:, self.classes] = proba
        return out


def unfit_reason(
    name: str,
    labels: NDArray[np.integer],
    rooms: Sequence[str],
    config: BaselineConfig | None = None,
) -> str | None:
    """Why the baseline ``name`` cannot be fitted on training ``labels`` (indices into
    ``rooms``), or None. A user's drive may pass a room in a few frames: the SVM's Platt
    scaling needs :data:`SVM_FOLDS` frames of every room it saw, kNN more frames in all than
    its neighbours; the other baselines fit on any."""
    config = config or BaselineConfig()
    counts = np.bincount(np.asarray(labels, dtype=np.int64), minlength=len(rooms))
    if name == "svm-poly2":
        rare = [f"{rooms[i]} has {int(n)}" for i, n in enumerate(counts) if 0 < n < SVM_FOLDS]
        if rare:
            return (
                f"Platt scaling on {SVM_FOLDS} folds needs {SVM_FOLDS} training frames of "
                f"each room; {', '.join(rare)}"
            )
    if name == "knn-l1" and int(counts.sum()) < config.knn_neighbors:
        return (
            f"{int(counts.sum())} training frames, fewer than its {config.knn_neighbors} neighbours"
        )
    return None


def fit_baseline(
    name: str,
    codes: NDArray[np.floating],
    labels: NDArray[np.integer],
    n_classes: int,
    config: BaselineConfig | None = None,
) -> FittedBaseline:
    """Fit the baseline ``name`` on codes (N, D) (a key of :data:`BASELINES`) or on tiny
    images (N, 768) (a key of :data:`PIXEL_BASELINES`), with labels (N,); one for which
    :func:`unfit_reason` has a reason is not to be asked for."""
    makers = {**BASELINES, **PIXEL_BASELINES}
    if name not in makers:
        raise ValueError(f"unknown baseline {name!r}; choose from {sorted(makers)}")
    config = config or BaselineConfig()
    x = np.asarray(codes, dtype=np.float64)
    y = np.asarray(labels, dtype=np.int64)
    classifier = makers[name](config)
    classifier.fit(x, y)
    classes = np.asarray(classifier.classes_, dtype=np.int64)  # type: ignore[attr-defined]
    return FittedBaseline(name, classifier, classes, n_classes)
