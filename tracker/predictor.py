"""The paper's adaptive angle predictor (section 5): one Widrow LMS linear predictor per stick angle.

    α̂[n+1] = m + Σ_k a_k[n] (α[n−k] − m)                        (5.1), a = (2, −1) at start
    ε[n]    = α[n] − α̂[n]                                          (5.2)
    a_k[n]  = a_k[n−1] + μ ε̄[n] ᾱ[n−1−k] / (δ + Σ_j ᾱ[n−1−j]²)     (5.3), ᾱ = quantised α − m

Choices the paper leaves open or that deviate from its text, made here:

* Centring (m): (5.1) has no constant term, so once the a_k stop summing to 1 a prediction is biased by
  (Σa − 1)·mean(α); on a gait signal with a 40° offset plain LMS ended up worse than the fixed (2, −1)
  predictor. The filter therefore runs on α − m, m an exponential running mean (rate ``mean_rate``,
  default 0.02/frame, ≈ 1.5 gait cycles), started at the first value. With Σa = 1 (the initial
  coefficients) m cancels, so the start-up behaviour is exactly the paper's linear extrapolation.
* Regressor index: the update uses the values the prediction of frame n was made from, ᾱ[n−1−k], i.e. the
  LMS gradient of ε[n]²; (5.3) as printed pairs ε̄[n] with ᾱ[n−k], which contains the target itself.
* Quantisation: ε̄ and ᾱ are rounded to a step ``quant`` (degrees, default 0.25°). Rounding the error makes
  a dead zone of ±quant/2 in which the coefficients do not move, so an exactly predictable motion (a ramp)
  keeps its coefficients exactly; quant = 0 disables it.
* Normalisation (NLMS): plain LMS is stable only for μ < 2 / (N·E[ᾱ²]), so a μ right for a ±10° angle
  diverges on a ±60° one. Dividing by δ + Σ ᾱ² makes μ dimensionless and stable for 0 < μ < 2 at any
  amplitude. δ (deg², default 1000 ≈ (32°)²) keeps the step small for small swings and while ᾱ passes
  through 0, where Σ ᾱ² vanishes; below ~20° amplitude this is plain LMS with μ/δ = 1e-4 deg⁻².
  ``normalised=False`` gives textbook LMS with μ in deg⁻². Defaults μ = 0.1, δ = 1000 came from a sweep
  on synthetic gait-like angles (amplitudes 8–60°, noise 0.5–2°, periods 30–41 frames).
* Angles are unwrapped against the previous value and the state is shifted by whole turns so the latest
  value lies in (−180°, 180°]; the centred filter is shift-invariant, so this changes nothing else.
  Predictions are returned wrapped to (−180°, 180°].
"""

from __future__ import annotations

import numpy as np

from tracker.figure import N_STICKS, wrap_deg

PREDICTOR_KINDS = ("adaptive", "fixed", "none")


class AnglePredictor:
    """Per-angle adaptive linear predictor of the next frame's angles (degrees), vectorised over angles."""

    def __init__(
        self,
        n_angles: int = N_STICKS,
        order: int = 2,
        mu: float = 0.1,
        quant: float = 0.25,
        init: tuple[float, ...] | None = (2.0, -1.0),
        delta: float = 1000.0,
        normalised: bool = True,
        mean_rate: float = 0.02,
    ) -> None:
        if order < 1 or n_angles < 1 or mu < 0 or quant < 0 or delta < 0 or not 0 <= mean_rate <= 1:
            raise ValueError("need order, n_angles ≥ 1; mu, quant, delta ≥ 0; 0 ≤ mean_rate ≤ 1")
        if init is None:
            init = (1.0,) if order == 1 else (2.0, -1.0)
        if len(init) > order:
            raise ValueError(f"{len(init)} initial coefficients for order {order}")
        init = tuple(init) + (0.0,) * (order - len(init))
        self.n_angles = n_angles
        self.order = order
        self.mu = float(mu)
        self.quant = float(quant)
        self.delta = float(delta)
        self.normalised = normalised
        self.mean_rate = float(mean_rate)
        self._init = np.asarray(init, dtype=float)
        self.reset()

    def reset(self) -> None:
        """Forget the history and restore the initial coefficients."""
        self._coef = np.tile(self._init, (self.n_angles, 1))
        self._hist = np.zeros((self.n_angles, self.order))  # column k holds α[n−k], unwrapped
        self._mean = np.zeros(self.n_angles)
        self._count = 0

    def copy(self) -> AnglePredictor:
        """An independent copy (what copy.deepcopy gives, without its per-object bookkeeping): the
        tracker keeps one before every update, for the other leg labelling at a crossing."""
        other = object.__new__(type(self))
        other.__dict__.update(self.__dict__)
        other._coef, other._hist, other._mean = self._coef.copy(), self._hist.copy(), self._mean.copy()
        return other

    @property
    def coefficients(self) -> np.ndarray:
        """Current coefficients a_k, shape (n_angles, order)."""
        return self._coef.copy()

    @property
    def ready(self) -> bool:
        """True once enough values were fed for (5.1) to be used (otherwise the last value is held)."""
        return self._count >= self.order

    def _q(self, x: np.ndarray) -> np.ndarray:
        return x if self.quant == 0 else self.quant * np.round(x / self.quant)

    def _raw_prediction(self) -> np.ndarray:
        if self.ready:
            return self._mean + np.sum(self._coef * (self._hist - self._mean[:, None]), axis=1)
        return self._hist[:, 0].copy()

    def update(self, alpha: np.ndarray, valid_mask: np.ndarray | None = None) -> None:
        """Feed the measured angles of frame n: adapt on this frame's prediction error, then shift history.

        Angles where ``valid_mask`` is False (a poor fit, e.g. a hidden arm) enter the history but do not
        adapt the coefficients; NaN angles are replaced by their prediction and do not adapt either.
        """
        alpha = np.asarray(alpha, dtype=float).reshape(self.n_angles)
        valid = np.isfinite(alpha)
        if valid_mask is not None:
            valid &= np.asarray(valid_mask, dtype=bool).reshape(self.n_angles)
        if self._count == 0:
            if not np.all(np.isfinite(alpha)):
                raise ValueError("the first angles fed to the predictor must be finite")
            value = wrap_deg(alpha)
            self._mean = value.copy()
        else:
            pred = self._raw_prediction()
            value = np.where(np.isfinite(alpha), self._hist[:, 0] + wrap_deg(alpha - self._hist[:, 0]), pred)
            if self.ready and self.mu > 0:
                self._adapt(value - pred, valid)
        self._hist = np.roll(self._hist, 1, axis=1)
        self._hist[:, 0] = value
        self._mean += self.mean_rate * np.where(valid, value - self._mean, 0.0)
        turns = value - wrap_deg(value)  # whole turns only: keep α[n] in (−180, 180]
        self._hist -= turns[:, None]
        self._mean -= turns
        self._count += 1

    def _adapt(self, err: np.ndarray, valid: np.ndarray) -> None:
        xq = self._q(self._hist - self._mean[:, None])
        step = self.mu * self._q(err)
        if self.normalised:
            step = step / (self.delta + np.sum(xq * xq, axis=1))
        self._coef += np.where(valid, step, 0.0)[:, None] * xq

    def permute(self, order: np.ndarray) -> None:
        """Re-index the angles (angle i takes the state of angle order[i]), e.g. to exchange two legs."""
        self._coef, self._hist, self._mean = self._coef[order], self._hist[order], self._mean[order]

    def predict(self) -> np.ndarray:
        """α̂ for the next frame (degrees, wrapped to (−180, 180]); the last value until ``ready``."""
        if self._count == 0:
            raise RuntimeError("predict() called before any angles were fed")
        return wrap_deg(self._raw_prediction())


def make_predictor(kind: str, n_angles: int = N_STICKS, **kwargs: float) -> AnglePredictor:
    """Predictor for the ablation: "adaptive" (the paper's), "fixed" (a = 2, −1 forever), "none" (hold)."""
    if kind == "adaptive":
        return AnglePredictor(n_angles, **kwargs)
    if kind == "fixed":
        return AnglePredictor(n_angles, order=2, mu=0.0, init=(2.0, -1.0))
    if kind == "none":
        return AnglePredictor(n_angles, order=1, mu=0.0, init=(1.0,))
    raise ValueError(f"unknown predictor kind {kind!r}; expected one of {', '.join(PREDICTOR_KINDS)}")
