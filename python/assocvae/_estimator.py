"""scikit-learn's estimator conventions without scikit-learn.

:class:`Estimator` gives a model ``get_params`` / ``set_params`` (the
constructor's arguments, read from its signature, with nested ``a__b``
names), a ``__repr__`` that lists the arguments that differ from their
defaults, and the tag protocol of scikit-learn >= 1.6 (``__sklearn_tags__``,
built from scikit-learn's own ``Tags`` objects, imported only when asked, so
the package never needs scikit-learn), plus the older ``_more_tags`` /
``_get_tags`` dictionaries. The conventions the models follow with it:
constructor arguments are stored as given and checked in ``fit``; what ``fit``
learns ends with an underscore; ``n_features_in_`` is the width ``fit`` saw.

:class:`RegressorScore` adds scikit-learn's regressor ``score``: the
coefficient of determination R^2 of every output column, averaged with equal
weights (scikit-learn's ``r2_score(..., multioutput="uniform_average")``).
"""

from __future__ import annotations

import importlib
import inspect
import sys
from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike

__all__ = [
    "Estimator",
    "RegressorScore",
    "NotFittedError",
    "FROM_MODEL",
    "ModelDefault",
    "r2_score",
    "check_input",
    "not_fitted",
    "same_value",
]


class NotFittedError(RuntimeError, ValueError, AttributeError):
    """A fitted attribute or method was used before ``fit``.

    A ``RuntimeError`` (what the package raised before), and a ``ValueError``
    and ``AttributeError`` like scikit-learn's ``NotFittedError``, so
    ``hasattr(model, "precisions_")`` is False on an unfitted model.
    """


class _FromModel:
    """Default of a ``fit`` argument that the model's constructor also sets: the model's value is used."""

    _instance: ClassVar[_FromModel | None] = None

    def __new__(cls) -> _FromModel:
        if cls._instance is None:
            cls._instance = super().__new__(cls)
        return cls._instance

    def __repr__(self) -> str:
        return "<the model's setting>"

    def __reduce__(self) -> str:
        return "FROM_MODEL"


#: Default of ``fit`` arguments that a constructor argument of the same name sets.
FROM_MODEL = _FromModel()


class ModelDefault(int):
    """An integer default of a ``fit`` argument that the constructor also sets.

    It equals the constructor's default (so the signature reads as before),
    and ``fit`` replaces it, by identity, with the model's value; an integer
    passed to ``fit`` is used as given.
    """

    def __repr__(self) -> str:
        return int.__repr__(self)


def same_value(a: Any, b: Any) -> bool:
    """Whether two parameter values are the same (identity, or equal scalars, sequences or arrays)."""
    if a is b:
        return True
    if type(a) is not type(b) and not (isinstance(a, (int, float)) and isinstance(b, (int, float))):
        return False
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return bool(np.shape(a) == np.shape(b) and np.array_equal(a, b))
    try:
        return bool(a == b)
    except (TypeError, ValueError):  # comparisons that do not give one truth value
        return False


def check_input(x: object, name: str, *, n_features: int | None = None, model: str = "the model") -> None:
    """Refuse, with scikit-learn's wording and the argument's name, what ``as_array`` would word otherwise.

    Sparse matrices (TypeError), complex values, a 1-D array where rows of
    features are expected ("Reshape your data"), zero features, and (with
    ``n_features``) a width other than the fitted one (ValueError). Anything
    else is left to :func:`assocvae._validate.as_array`.
    """
    if hasattr(x, "tocsr") and hasattr(x, "nnz"):
        raise TypeError(
            f"{name}: a sparse matrix was given but dense data is required; use {name}.toarray() "
            "(sparse input is not supported)"
        )
    try:
        a = x if isinstance(x, np.ndarray) else np.asarray(x)
    except (TypeError, ValueError):  # ragged and the like: as_array names it
        return
    if a.dtype.kind == "c":
        raise ValueError(f"{name}: Complex data not supported (expected a real array, got {a.dtype})")
    if a.dtype.kind not in "iuf":  # strings, objects, booleans: as_array refuses them with TypeError
        return
    if a.ndim == 1:
        raise ValueError(
            f"{name}: expected a 2-D array (N, D), got shape {a.shape}; Reshape your data with "
            f"{name}.reshape(-1, 1) if it has a single feature or {name}.reshape(1, -1) if it is a single sample"
        )
    if a.ndim == 2 and a.shape[1] == 0:
        raise ValueError(f"{name}: 0 feature(s) (shape={a.shape}) while a minimum of 1 is required.")
    if n_features is not None and a.ndim == 2 and a.shape[1] != n_features:
        raise ValueError(
            f"{name}: {name} has {a.shape[1]} features, but {model} is expecting {n_features} features as input "
            f"(expected shape (N, {n_features}))"
        )


def not_fitted(message: str) -> NotFittedError:
    """A :class:`NotFittedError`; also scikit-learn's ``NotFittedError`` when scikit-learn is loaded already.

    scikit-learn is not imported here: a program that never imports it gets the package's class alone.
    """
    sk = sys.modules.get("sklearn.exceptions")
    base = getattr(sk, "NotFittedError", None) if sk is not None else None
    if not isinstance(base, type) or not issubclass(base, Exception):
        return NotFittedError(message)
    cls = _BOTH.get(base)
    if cls is None:
        cls = type(
            "NotFittedError", (NotFittedError, base), {"__module__": __name__, "__doc__": NotFittedError.__doc__}
        )
        _BOTH[base] = cls
    return cls(message)


_BOTH: dict[type, type[NotFittedError]] = {}


def r2_score(y_true: ArrayLike, y_pred: ArrayLike) -> float:
    """R^2 of every column of ``y_true`` (N, D) predicted by ``y_pred``, averaged over the columns.

    A column without variance scores 1 when predicted exactly and 0 otherwise
    (scikit-learn's ``force_finite``); a 1-D ``y`` is one column.
    """
    yt = np.asarray(y_true, dtype=np.float64)
    yp = np.asarray(y_pred, dtype=np.float64)
    if yt.ndim == 1:
        yt = yt[:, None]
    if yp.ndim == 1:
        yp = yp[:, None]
    if yt.shape != yp.shape:
        raise ValueError(f"y: expected shape {yp.shape} (the predictions'), got {yt.shape}")
    resid = ((yt - yp) ** 2).sum(axis=0)
    total = ((yt - yt.mean(axis=0)) ** 2).sum(axis=0)
    ok = total > 0
    r2 = np.where(resid == 0, 1.0, 0.0)
    r2[ok] = 1.0 - resid[ok] / total[ok]
    return float(r2.mean())


class Estimator:
    """Parameters, representation and tags in scikit-learn's conventions (module doc).

    Class attributes a model sets: ``_estimator_type`` (``"regressor"``,
    ``"classifier"``, ``"DensityEstimator"``, or None), ``_fitted_attr`` (an
    attribute that exists once fitted), ``_tag_overrides`` (keyword changes to
    scikit-learn's ``InputTags``, ``TargetTags`` and top-level ``Tags``,
    prefixed ``input_``, ``target_`` or not), ``_transformer`` (has
    ``transform``), and ``_param_names`` (only when the parameters are not
    all of ``__init__``'s arguments).
    """

    _estimator_type: ClassVar[str | None] = None
    _fitted_attr: ClassVar[str] = "n_features_in_"
    _tag_overrides: ClassVar[dict[str, Any]] = {}
    _transformer: ClassVar[bool] = False
    _param_names: ClassVar[tuple[str, ...] | None] = None

    # ------------------------------------------------------------ parameters
    @classmethod
    def _get_param_names(cls) -> list[str]:
        """The constructor's argument names, sorted (``*args`` / ``**kwargs`` are refused)."""
        if cls._param_names is not None:
            return sorted(cls._param_names)
        sig = inspect.signature(cls.__init__)
        names = []
        for p in list(sig.parameters.values())[1:]:
            if p.kind in (p.VAR_POSITIONAL, p.VAR_KEYWORD):
                raise TypeError(f"{cls.__name__}.__init__ takes *args or **kwargs: its parameters cannot be listed")
            names.append(p.name)
        return sorted(names)

    @classmethod
    def _param_defaults(cls) -> dict[str, Any]:
        sig = inspect.signature(cls.__init__)
        return {n: p.default for n, p in sig.parameters.items() if p.default is not inspect.Parameter.empty}

    def get_params(self, deep: bool = True) -> dict[str, Any]:
        """The constructor's arguments as stored; with ``deep``, also ``name__sub`` of nested estimators."""
        out: dict[str, Any] = {}
        for name in self._get_param_names():
            value = getattr(self, name)
            if deep and hasattr(value, "get_params") and not isinstance(value, type):
                out.update((f"{name}__{k}", v) for k, v in value.get_params(deep=True).items())
            out[name] = value
        return out

    def set_params(self, **params: Any) -> Any:
        """Set constructor arguments (``name__sub`` for a nested estimator's); returns ``self``.

        Values are stored as given and checked by the next ``fit``.
        """
        if not params:
            return self
        valid = self._get_param_names()
        nested: dict[str, dict[str, Any]] = {}
        for key, value in params.items():
            name, sep, sub = key.partition("__")
            if name not in valid:
                raise ValueError(
                    f"set_params: invalid parameter {name!r} for {type(self).__name__}; valid parameters are {valid}"
                )
            if sep:
                nested.setdefault(name, {})[sub] = value
            else:
                setattr(self, name, value)
        for name, sub_params in nested.items():
            inner = getattr(self, name)
            if not hasattr(inner, "set_params"):
                raise ValueError(f"set_params: {name!r} of {type(self).__name__} has no parameters of its own")
            inner.set_params(**sub_params)
        self._params_changed()
        return self

    def _params_changed(self) -> None:
        """Called after :meth:`set_params` (models that keep derived state refresh it here)."""

    def __repr__(self) -> str:
        defaults = self._param_defaults()
        shown = []
        for name in self._get_param_names():
            value = getattr(self, name)
            if name in defaults and same_value(value, defaults[name]):
                continue
            text = repr(value)
            if len(text) > 60:
                text = text[:28] + "..." + text[-28:]
            shown.append(f"{name}={text}")
        return f"{type(self).__name__}({', '.join(shown)})"

    # ------------------------------------------------------------ fitted state
    def __sklearn_is_fitted__(self) -> bool:
        """Whether ``fit`` has run (scikit-learn's ``check_is_fitted`` asks this)."""
        return hasattr(self, self._fitted_attr)

    def _require_fitted(self, how: str = "fit") -> None:
        if not self.__sklearn_is_fitted__():
            raise not_fitted(f"this {type(self).__name__} is not fitted yet: call {how} first")

    # ------------------------------------------------------------ tags
    def __sklearn_tags__(self) -> Any:
        """scikit-learn's ``Tags`` of this model (needs scikit-learn >= 1.6, imported here only)."""
        sk = importlib.import_module("sklearn.utils")  # only here: scikit-learn stays optional
        Tags, InputTags, TargetTags = sk.Tags, sk.InputTags, sk.TargetTags
        TransformerTags, ClassifierTags, RegressorTags = sk.TransformerTags, sk.ClassifierTags, sk.RegressorTags

        over = dict(self._tag_overrides)
        kind = self._estimator_type
        target = TargetTags(required=kind in ("regressor", "classifier"))
        inputs = InputTags()
        top: dict[str, Any] = {}
        for key, value in over.items():
            if key.startswith("input_"):
                setattr(inputs, key[len("input_") :], value)
            elif key.startswith("target_"):
                setattr(target, key[len("target_") :], value)
            else:
                top[key] = value
        return Tags(
            estimator_type=kind,
            target_tags=target,
            transformer_tags=TransformerTags() if self._transformer else None,
            classifier_tags=ClassifierTags() if kind == "classifier" else None,
            regressor_tags=RegressorTags() if kind == "regressor" else None,
            input_tags=inputs,
            **top,
        )

    def _more_tags(self) -> dict[str, Any]:
        """The tags as scikit-learn < 1.6 named them (its ``_get_tags`` merges them over its defaults)."""
        over = self._tag_overrides
        kind = self._estimator_type
        x_types = ["2darray"]
        if over.get("input_one_d_array") and not over.get("input_two_d_array", True):
            x_types = ["1dlabels"]
        if over.get("input_string"):
            x_types.append("string")
        return {
            "allow_nan": bool(over.get("input_allow_nan", False)),
            "requires_y": kind in ("regressor", "classifier"),
            "multioutput": bool(over.get("target_multi_output", False)),
            "multioutput_only": not over.get("target_single_output", True),
            "X_types": x_types,
            "non_deterministic": bool(over.get("non_deterministic", False)),
            "requires_fit": True,
        }

    def _get_tags(self) -> dict[str, Any]:
        """scikit-learn < 1.6's full tag dictionary: its defaults with :meth:`_more_tags` over them."""
        tags = {
            "array_api_support": False,
            "allow_nan": False,
            "binary_only": False,
            "multilabel": False,
            "multioutput": False,
            "multioutput_only": False,
            "no_validation": False,
            "non_deterministic": False,
            "pairwise": False,
            "poor_score": False,
            "preserves_dtype": [np.float64],
            "requires_fit": True,
            "requires_positive_X": False,
            "requires_positive_y": False,
            "requires_y": False,
            "stateless": False,
            "X_types": ["2darray"],
            "_skip_test": False,
            "_xfail_checks": False,
        }
        tags.update(self._more_tags())
        return tags


class RegressorScore:
    """``score(X, y)``: R^2 of ``predict(X)`` against ``y``, averaged over the output columns (:func:`r2_score`)."""

    def predict(self, X: ArrayLike) -> np.ndarray:  # pragma: no cover - every user defines it
        raise NotImplementedError

    def score(self, X: ArrayLike, y: ArrayLike, sample_weight: None = None) -> float:
        """R^2 of the predictions for ``X`` against ``y`` (N, D), the columns weighted equally (1 is perfect)."""
        if sample_weight is not None:
            raise TypeError("sample_weight: not supported (give None)")
        return r2_score(y, self.predict(X))
