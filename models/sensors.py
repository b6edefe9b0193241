"""Discrete GPR sensor model of problem 1 (2.2)-(2.3), information value (4.8), metrics (5.1)-(5.3).

The Bayesian-network GPR model of [32] is not given in the dissertation
(see docs/deviations.md, (2.2)), so the toolkit builds a documented discrete one of the same shape:

* the target class ``theta`` has two values, ``("target", "clutter")``
  (``zeta_1, zeta_2`` of 5.1);
* the environmental condition ``e`` (soil moisture) takes one of
  ``("dry", "moist", "wet")``, known for every target, with a uniform prior
  ``p(e)`` (5.1);
* the measurement ``z`` is the GPR return amplitude quantised into
  ``("none", "weak", "medium", "strong")``.

The tables ``p(z | theta, e)`` come from a latent-amplitude model: the
normalised return is ``a ~ N(+1, s_e^2)`` over a target and
``a ~ N(-1, s_e^2)`` over clutter, and ``z`` is the bin of ``a`` between the
thresholds ``(-1, 0, 1)``. Wetter soil attenuates and scatters the radar, so
the noise grows with moisture, ``s_e = (0.6, 1.0, 1.8)``, and the sensor's
accuracy (and the information value (4.8) of a measurement) falls with ``e``.

The prior ``p(theta)`` of each target comes from a simulated airborne IR pass
(5.1): an IR sensor of the same construction (one condition, noise 1.2,
three levels) measures every target once and Bayes' rule (2.3) turns a
base rate into ``p(theta)``.

Conventions: classes, conditions and levels are 0-based integer indices;
information values are in nats. A target counts as correctly classified when
its true class has strictly the largest belief (a tie is not a
classification).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy import stats

from sensorplan.models import information, validation
from sensorplan.models.errors import InputError

CLASSES = ("target", "clutter")
TARGET, CLUTTER = 0, 1
GPR_CONDITIONS = ("dry", "moist", "wet")
GPR_LEVELS = ("none", "weak", "medium", "strong")
GPR_NOISE = (0.6, 1.0, 1.8)
IR_NOISE = 1.2


@dataclass(frozen=True)
class DiscreteSensorModel:
    """A discrete sensor model ``p(z | theta, e)`` (2.2) with a prior ``p(e)``.

    Attributes
    ----------
    likelihood : ndarray, shape (n_e, n_theta, n_z)
        ``likelihood[e, theta, z] = p(z | theta, e)``; each ``[e, theta, :]``
        sums to one. Stored read-only.
    conditions : tuple of str
        Names of the environmental conditions ``e`` (length ``n_e``).
    levels : tuple of str
        Names of the measurement levels ``z`` (length ``n_z``).
    classes : tuple of str
        Names of the classes ``theta`` (length ``n_theta``).
    condition_prior : ndarray, shape (n_e,)
        ``p(e)``; uniform when not given.
    """

    likelihood: np.ndarray
    conditions: tuple
    levels: tuple
    classes: tuple = CLASSES
    condition_prior: np.ndarray = field(default=None)

    def __post_init__(self):
        table = validation.as_array("likelihood", self.likelihood, ndim=3)
        n_e, n_theta, n_z = table.shape
        for name, labels, size in (("conditions", self.conditions, n_e),
                                   ("classes", self.classes, n_theta), ("levels", self.levels, n_z)):
            if len(labels) != size:
                raise InputError(name, f"expected {size} names to match likelihood shape {table.shape}")
        table = information.distribution("likelihood", table)
        prior = (np.full(n_e, 1.0 / n_e) if self.condition_prior is None
                 else information.distribution("condition_prior", self.condition_prior, axis_size=n_e))
        for array in (table, prior):
            array.setflags(write=False)
        object.__setattr__(self, "likelihood", table)
        object.__setattr__(self, "condition_prior", prior)
        for name in ("conditions", "levels", "classes"):
            object.__setattr__(self, name, tuple(getattr(self, name)))

    @property
    def n_conditions(self) -> int:
        return self.likelihood.shape[0]

    @property
    def n_classes(self) -> int:
        return self.likelihood.shape[1]

    @property
    def n_levels(self) -> int:
        return self.likelihood.shape[2]

    def table(self, e: int) -> np.ndarray:
        """``p(z | theta, e)`` for one condition, shape (n_theta, n_z)."""
        return self.likelihood[_index("e", e, self.n_conditions)]


def quantised_gaussian_likelihood(noise, thresholds, means=(1.0, -1.0)) -> np.ndarray:
    """``p(z | theta, e)`` of a latent amplitude ``a ~ N(means[theta], noise[e]^2)`` binned at ``thresholds``.

    Parameters
    ----------
    noise : sequence of float, length n_e
        Standard deviation of the amplitude under each condition (> 0).
    thresholds : sequence of float, length n_z - 1
        Increasing bin edges.
    means : sequence of float, length n_theta
        Mean amplitude of each class.

    Returns
    -------
    ndarray, shape (n_e, n_theta, n_z)
    """
    s = validation.as_array("noise", noise, ndim=1)
    if np.any(s <= 0):
        raise InputError("noise", "standard deviations must be positive")
    edges = validation.as_array("thresholds", thresholds, ndim=1)
    if np.any(np.diff(edges) <= 0):
        raise InputError("thresholds", "bin edges must be strictly increasing")
    mu = validation.as_array("means", means, ndim=1)
    cdf = stats.norm.cdf((edges[None, None, :] - mu[None, :, None]) / s[:, None, None])
    ones = np.ones(cdf.shape[:2] + (1,))
    return np.diff(np.concatenate([0.0 * ones, cdf, ones], axis=-1), axis=-1)


def gpr_sensor_model(noise=GPR_NOISE) -> DiscreteSensorModel:
    """The toolkit's GPR model: 2 classes, 3 soil conditions, 4 return levels (module docstring).

    Parameters
    ----------
    noise : sequence of 3 floats
        Amplitude noise ``s_e`` for dry, moist and wet soil.
    """
    if len(noise) != len(GPR_CONDITIONS):
        raise InputError("noise", f"expected {len(GPR_CONDITIONS)} values (dry, moist, wet)")
    table = quantised_gaussian_likelihood(noise, thresholds=(-1.0, 0.0, 1.0))
    return DiscreteSensorModel(table, GPR_CONDITIONS, GPR_LEVELS)


def ir_sensor_model(noise: float = IR_NOISE) -> DiscreteSensorModel:
    """The simulated airborne IR sensor of the prior pass: one condition, levels ``(cold, neutral, hot)``."""
    table = quantised_gaussian_likelihood([noise], thresholds=(-0.5, 0.5))
    return DiscreteSensorModel(table, ("airborne",), ("cold", "neutral", "hot"))


# --------------------------------------------------------------------------
# Bayesian updates and information value
# --------------------------------------------------------------------------
def _index(field_name: str, value, size: int) -> np.ndarray | int:
    arr = np.asarray(value)
    if arr.dtype.kind not in "iu" and not (arr.dtype.kind == "f" and np.all(arr == np.round(arr))):
        raise InputError(field_name, f"expected integer indices in 0..{size - 1}, got {value!r}")
    arr = arr.astype(int)
    if np.any(arr < 0) or np.any(arr >= size):
        raise InputError(field_name, f"expected indices in 0..{size - 1}, got {value!r}")
    return int(arr) if arr.ndim == 0 else arr


def _beliefs(prior, model: DiscreteSensorModel) -> np.ndarray:
    return information.distribution("prior", prior, axis_size=model.n_classes)


def posterior(prior, z, e, model: DiscreteSensorModel) -> np.ndarray:
    """Bayes' rule (2.3): ``p(theta | z, e) ∝ p(z | theta, e) p(theta)``.

    Parameters
    ----------
    prior : array_like, shape (n_theta,) or (M, n_theta)
        Current belief(s) ``p(theta)``.
    z : int or array_like of int, shape () or (M,)
        Measurement level(s).
    e : int or array_like of int, shape () or (M,)
        Known condition(s).
    model : DiscreteSensorModel

    Returns
    -------
    ndarray, same shape as ``prior``

    Raises
    ------
    InputError
        Bad indices, or a measurement of probability zero under ``prior``.
    """
    p = _beliefs(prior, model)
    z_ = _index("z", z, model.n_levels)
    e_ = _index("e", e, model.n_conditions)
    lik = model.likelihood[e_, :, z_]                   # (..., n_theta)
    unnormalised = lik * p
    evidence = unnormalised.sum(axis=-1, keepdims=True)
    if np.any(evidence <= 0):
        raise InputError("z", "measurement has probability zero under the prior")
    return unnormalised / evidence


def expected_information_value(prior, e, model: DiscreteSensorModel):
    """``V_i`` (4.8): expected conditional mutual information ``E_z I(theta; z | e)`` in nats.

    ``V_i = H(theta) - sum_z p(z | e) H(theta | z, e)`` with
    ``p(z | e) = sum_theta p(z | theta, e) p(theta)``; computed by
    :func:`sensorplan.models.information.expected_conditional_mutual_information` (3.17).

    Parameters
    ----------
    prior : array_like, shape (n_theta,) or (M, n_theta)
        Belief(s) ``p(theta)`` of the target(s).
    e : int or array_like of int, shape () or (M,)
        Known condition of each target.
    model : DiscreteSensorModel

    Returns
    -------
    float or ndarray, shape (M,)
        ``0 <= V_i <= H(theta)``; zero once a belief is certain.
    """
    p = _beliefs(prior, model)
    e_ = _index("e", e, model.n_conditions)
    if np.ndim(e_) == 0:
        return information.expected_conditional_mutual_information(p, model.likelihood[e_])
    p, e_ = np.broadcast_arrays(p, np.asarray(e_)[..., None])
    e_ = e_[..., 0]
    values = np.empty(e_.shape)
    for condition in np.unique(e_):
        mask = e_ == condition
        values[mask] = information.expected_conditional_mutual_information(p[mask], model.likelihood[condition])
    return values


def sample_measurement(theta, e, model: DiscreteSensorModel, rng: np.random.Generator):
    """Draw ``z ~ p(z | theta, e)`` for one or many targets (int or ndarray of int)."""
    theta_ = _index("theta", theta, model.n_classes)
    e_ = _index("e", e, model.n_conditions)
    probabilities = model.likelihood[e_, theta_]
    cumulative = np.cumsum(probabilities, axis=-1)
    u = rng.random(np.shape(cumulative)[:-1] + (1,))
    z = np.minimum(np.sum(cumulative < u, axis=-1), model.n_levels - 1)
    return int(z) if np.ndim(z) == 0 else z


def observe(belief, theta, e, model: DiscreteSensorModel, rng: np.random.Generator):
    """One GPR look at target(s) of true class ``theta``: sample ``z`` and update by (2.3).

    Returns
    -------
    z : int or ndarray of int
    belief : ndarray
        The posterior.
    """
    z = sample_measurement(theta, e, model, rng)
    return z, posterior(belief, z, e, model)


def random_conditions(n_targets: int, model: DiscreteSensorModel, rng: np.random.Generator) -> np.ndarray:
    """Draw the conditions ``e_i ~ p(e)`` of ``n_targets`` targets, shape (n_targets,)."""
    n = validation.positive_int("n_targets", n_targets, minimum=0)
    return rng.choice(model.n_conditions, size=n, p=model.condition_prior)


def simulate_ir_priors(classes, rng: np.random.Generator, base_rate: float = 0.5,
                       ir_model: DiscreteSensorModel | None = None) -> np.ndarray:
    """Priors ``p(theta_i)`` from a simulated airborne IR pass (5.1).

    Each target is seen once by the IR sensor (:func:`ir_sensor_model`) and its
    belief is Bayes' rule (2.3) applied to the base rate.

    Parameters
    ----------
    classes : array_like of int, shape (M,)
        True classes ``theta_i`` (0 = target, 1 = clutter).
    rng : numpy.random.Generator
    base_rate : float
        Prior probability of "target" before the IR pass, in (0, 1).
    ir_model : DiscreteSensorModel, optional
        Defaults to :func:`ir_sensor_model`.

    Returns
    -------
    ndarray, shape (M, 2)
    """
    if not 0.0 < float(base_rate) < 1.0:
        raise InputError("base_rate", f"expected a probability in (0, 1), got {base_rate!r}")
    model = ir_sensor_model() if ir_model is None else ir_model
    theta = np.atleast_1d(_index("classes", classes, model.n_classes))
    start = np.tile([base_rate, 1.0 - base_rate], (theta.size, 1))
    zeros = np.zeros(theta.size, dtype=int)
    z = np.atleast_1d(sample_measurement(theta, zeros, model, rng))
    return posterior(start, z, zeros, model)


# --------------------------------------------------------------------------
# classification and the metrics of 5.1
# --------------------------------------------------------------------------
def classify(beliefs) -> np.ndarray:
    """Most probable class of each belief, ``-1`` where the maximum is tied.

    Parameters
    ----------
    beliefs : array_like, shape (M, n_theta)

    Returns
    -------
    ndarray of int, shape (M,)
    """
    b = information.distribution("beliefs", np.atleast_2d(beliefs))
    best = np.argmax(b, axis=-1)
    tied = np.sum(b == b.max(axis=-1, keepdims=True), axis=-1) > 1
    return np.where(tied, -1, best)


def correctly_classified(beliefs, classes) -> int:
    """Number of targets whose true class has strictly the largest belief."""
    b = np.atleast_2d(beliefs)
    truth = np.atleast_1d(_index("classes", classes, b.shape[-1]))
    if truth.shape != b.shape[:1]:
        raise InputError("classes", f"expected {b.shape[0]} classes, got {truth.shape[0]}")
    return int(np.sum(classify(b) == truth))


def classification_performance(classes, ir_beliefs, gpr_beliefs) -> int:
    """``N_c = N_GPR - N_IR`` (5.1): targets correctly classified after GPR minus before it."""
    return correctly_classified(gpr_beliefs, classes) - correctly_classified(ir_beliefs, classes)


def distance_travelled(path) -> float:
    """``D`` (5.3): length of a sampled path, ``sum |p(k+1) - p(k)|`` over planar positions.

    Parameters
    ----------
    path : array_like, shape (N, >= 2)
        Sampled configurations; the first two columns are ``x, y`` (m).

    Returns
    -------
    float
        Distance (m); the polyline approximation of ``int |q_dot| dt`` of (5.3).
    """
    q = validation.as_array("path", path, ndim=2)
    if q.shape[1] < 2:
        raise InputError("path", f"expected columns x, y, ...; got shape {q.shape}")
    return float(np.sum(np.linalg.norm(np.diff(q[:, :2], axis=0), axis=1)))


def sensor_efficiency(n_c: float, distance: float) -> float:
    """``eta = 100 N_c / D`` (5.2): correct classifications per 100 m travelled.

    Raises
    ------
    InputError
        ``distance`` not positive.
    """
    d = float(distance)
    if not d > 0:
        raise InputError("distance", f"the distance travelled must be positive, got {distance!r}")
    return 100.0 * float(n_c) / d
