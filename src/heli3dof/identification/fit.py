"""The grey-box fit of Eq. 1 (and the lab extensions) to recorded angles and inputs.

What the data determine. With the inputs in newtons and the angles measured, Eq. 1 divided
by each axis's lever arm reads

    (J_ε/L_a) ε̈ = (G/L_a) cos ε + cos θ u1 − f_ε(ε̇)/L_a [− (J_ψ/L_a) sin ε cos ε ψ̇²]
    (J_ψ/L_a) ψ̈ = cos ε sin θ u1 − f_ψ(ψ̇)/L_a   [gyroscopic form: see model.extensions]
    (J_θ/L_h) θ̈ = u2 − f_θ(θ̇)/L_h

so only the four lumped parameters of Eq. 10 (``P_eps_J`` = J_ε/L_a, ``P_eps_G`` = G/L_a,
``P_psi`` = J_ψ/L_a, ``P_theta`` = J_θ/L_h) and the friction per lever arm appear: with
``--model lab`` the viscous coefficients b/L [N s/rad] and Coulomb torques c/L [N] per axis
(L = L_a for ε and ψ, L_h for θ; ``viscous_*``, ``coulomb_*``) and the rotor lag τ_r [s].
Masses, lengths and g on their own are not identifiable (any plant with the same ratios
moves the same); the Coulomb smoothing velocity is fixed at the plant's default; the yaw
encoder's offset is not separable from the yaw's initial angle (ψ enters no equation), the
roll and pitch offsets are (through cos ε, cos θ and sin θ). The measurement delay (whole
samples, ``DELAYS``) is chosen by a short output-error fit of the first clips for each
candidate (the likelihood, Σ log mean r² over the axes, decides), then checked against its
neighbours started from the converged fit (a rotor lag can mimic a sample of delay).

Method. (1) Equation error: angle derivatives by Savitzky–Golay, the model linear in its
parameters (both sides smoothed alike), for a start. (2) Output error:
the compiled plant (``replay``) simulated over clips of the training data, each clip from its
own initial state (nuisance parameters, with an offset of the roll and pitch encoders per
record), residuals weighted by each axis's noise level, ``scipy.optimize.least_squares``
(trf with bounds: Gauss–Newton steps, then a polish with the soft-L1 loss), the Jacobian
by forward differences of all parameters in one batched call (the clips' initial states
perturbed together: each clip only sees its own).
(3) Uncertainty: the initial states profiled out, the covariance of the rest by the
Newey–West (HAC) sandwich over each clip's residual series, so correlated residuals widen
the intervals instead of hiding. (4) Validation: on the held-out end of each record, clips of
the same length with only their initial states fitted (parameters fixed), MATLAB's
``compare`` fit 100 (1 − ‖y − ŷ‖ / ‖y − ȳ‖) per axis, and the residuals' whiteness.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
import scipy.optimize
import scipy.signal
import scipy.sparse

from ..errors import ConfigError, warn
from ..model.extensions import VECTOR as EXT_VECTOR
from ..model.params import VECTOR as PLANT_VECTOR
from ..validate import choice, integer, number
from .records import Record, Segment, usable

MODELS = ("ideal", "lab")
IDEAL_NAMES = ("P_eps_J", "P_eps_G", "P_psi", "P_theta")
LAB_NAMES = IDEAL_NAMES + (
    "viscous_eps", "viscous_psi", "viscous_theta",
    "coulomb_eps", "coulomb_psi", "coulomb_theta", "rotor_lag",
)  # fmt: skip
#: Units of every parameter the fit reports.
UNITS = {
    "P_eps_J": "kg m", "P_eps_G": "N", "P_psi": "kg m", "P_theta": "kg m",
    "viscous_eps": "N s/rad", "viscous_psi": "N s/rad", "viscous_theta": "N s/rad",
    "coulomb_eps": "N", "coulomb_psi": "N", "coulomb_theta": "N", "rotor_lag": "s",
    "offset_eps": "rad", "offset_theta": "rad",
}  # fmt: skip
AXES = ("eps", "psi", "theta")
#: The Coulomb smoothing velocity of the fitted model [rad/s] (``PlantExtensions``' default).
COULOMB_VELOCITY = 0.01
#: Candidate measurement delays [samples].
DELAYS = (0, 1, 2, 3)
#: The delay is screened on the first SCREEN_CLIPS clips of the training data, each
#: candidate fitted with SCREEN_NFEV evaluations; the best goes on.
SCREEN_CLIPS, SCREEN_NFEV = 3, 8
#: Evaluations of each neighbouring delay from the converged fit's parameters, on the first
#: NEIGHBOUR_CLIPS clips.
NEIGHBOUR_NFEV, NEIGHBOUR_CLIPS = 10, 6
#: Rotor lag the fit starts from [s].
INITIAL_LAG = 0.03
#: A clip whose residual is this many times the median clip's is left out (a stop, a bump).
OUTLIER_CLIP = 4.0
#: ... measured against at least this residual level [rad] (a tenth of an encoder count).
OUTLIER_FLOOR = 1.5e-4
#: Bartlett window of the HAC covariance [s].
HAC_WINDOW = 1.5
#: Lags of the whiteness test [samples].
WHITENESS_LAGS = 25


@dataclass(frozen=True)
class Options:
    """Fit settings: model ("ideal": Eq. 1; "lab": with friction, rotor lag and gyroscopic
    terms), holdout fraction of each record's end, clip length [s], RK4 substeps per sample,
    least-squares evaluations at most, delay (None: chosen from the data) [samples]."""

    model: str = "lab"
    holdout: float = 0.3
    clip: float = 3.0
    substeps: int = 2
    max_nfev: int = 20
    delay: int | None = None

    def __post_init__(self):
        choice(self.model, "identify model", MODELS)
        h = number(self.holdout, "identify holdout")
        if not 0.0 <= h < 0.9:
            raise ConfigError(f"identify holdout must be in [0, 0.9), got {h}")
        object.__setattr__(self, "holdout", h)
        object.__setattr__(self, "clip", number(self.clip, "identify clip", positive=True))
        object.__setattr__(self, "substeps", integer(self.substeps, "identify substeps", minimum=1))
        object.__setattr__(self, "max_nfev", integer(self.max_nfev, "identify max_nfev", minimum=1))
        if self.delay is not None:
            object.__setattr__(self, "delay", integer(self.delay, "identify delay"))

    @property
    def names(self) -> tuple[str, ...]:
        return IDEAL_NAMES if self.model == "ideal" else LAB_NAMES


# ---------------------------------------------------------------- data


@dataclass
class Data:
    """Concatenated clips of one split (train or holdout) for one delay: inputs u (n, 2),
    measured angles y (n, 3), flags of segment and clip starts, the clip and record of each
    sample, times t (n,) of the measurement [s]."""

    u: np.ndarray
    y: np.ndarray
    t: np.ndarray
    segment_start: np.ndarray
    clip_start: np.ndarray
    clip_of: np.ndarray
    record_of: np.ndarray

    @property
    def clips(self) -> int:
        return int(self.clip_of.max()) + 1 if self.clip_of.size else 0

    def head(self, clips: int) -> Data:
        """The first ``clips`` clips."""
        n = int(np.searchsorted(self.clip_of, clips))
        return Data(self.u[:n], self.y[:n], self.t[:n], self.segment_start[:n],
                    self.clip_start[:n], self.clip_of[:n], self.record_of[:n])  # fmt: skip

    def subset(self, keep: np.ndarray) -> Data:
        """The clips flagged in ``keep`` (C,), renumbered; each starts a segment of its own
        (the rotors restart at the command there)."""
        rows = keep[self.clip_of]
        new_id = np.cumsum(keep) - 1
        start = self.segment_start[rows] | self.clip_start[rows]
        return Data(self.u[rows], self.y[rows], self.t[rows], start, self.clip_start[rows],
                    new_id[self.clip_of[rows]], self.record_of[rows])  # fmt: skip

    def clip_rows(self) -> list[np.ndarray]:
        starts = np.flatnonzero(self.clip_start)
        ends = [*starts[1:], self.clip_of.size]
        return [np.arange(a, b) for a, b in zip(starts, ends, strict=True)]


def _split(records, segments, delay, holdout, clip_samples):
    """(train, holdout) ``Data`` for ``delay``: each segment shifted by the delay (y[k + d]
    pairs with u[k]), cut where its record's held-out end begins, then cut into clips."""
    parts: dict[str, list[tuple[int, int, int]]] = {"train": [], "holdout": []}
    for s in segments:
        r = records[s.record]
        cut = int(round((1.0 - holdout) * r.t.size)) if holdout > 0 else r.t.size
        a, b = s.start, s.stop - delay
        for name, lo, hi in (("train", a, min(b, cut)), ("holdout", max(a, cut), b)):
            if hi - lo >= max(20, clip_samples // 4):
                parts[name].append((s.record, lo, hi))
    out: list[Data | None] = []
    for name in ("train", "holdout"):
        us, ys, ts, seg, cs, co, ro = [], [], [], [], [], [], []
        clip = 0
        for rec, lo, hi in parts[name]:
            r = records[rec]
            m = hi - lo
            bounds = list(range(0, m, clip_samples))
            if len(bounds) > 1 and m - bounds[-1] < clip_samples // 2:
                bounds.pop()  # a short remainder joins the clip before it
            flags = np.zeros(m, bool)
            flags[bounds] = True
            ids = np.cumsum(flags) - 1 + clip
            clip = int(ids[-1]) + 1
            us.append(r.u[lo:hi])
            ys.append(r.y[lo + delay : hi + delay])
            ts.append(r.t[lo + delay : hi + delay])
            first = np.zeros(m, bool)
            first[0] = True
            seg.append(first)
            cs.append(flags)
            co.append(ids)
            ro.append(np.full(m, rec))
        if us:
            out.append(Data(np.concatenate(us), np.concatenate(ys), np.concatenate(ts),
                            np.concatenate(seg), np.concatenate(cs), np.concatenate(co),
                            np.concatenate(ro)))  # fmt: skip
        else:
            out.append(None)
    return out[0], out[1]


# ---------------------------------------------------------------- the model


def plant_vector(theta: np.ndarray) -> np.ndarray:
    """``HeliParams.vector()`` of a plant with L_a = L_h = 1 m and the four lumped
    parameters ``theta[:4]`` (the dynamics depend on nothing else)."""
    je, g, jp, jt = theta[0], theta[1], theta[2], theta[3]
    return PLANT_VECTOR.pack(**{
        "G/J_eps": g / je, "L_a/J_eps": 1.0 / je, "L_a/J_psi": 1.0 / jp,
        "L_h/J_theta": 1.0 / jt, "1/J_eps": 1.0 / je, "1/J_psi": 1.0 / jp, "1/J_theta": 1.0 / jt,
    })  # fmt: skip


def extension_vector(theta: np.ndarray, model: str) -> np.ndarray:
    """``PlantExtensions.vector()`` of the fitted model: friction per lever arm (with
    L_a = L_h = 1 m), rotor lag, gyroscopic terms; no stops and no force limits (the inputs
    recorded are those applied)."""
    lab = model == "lab"
    return EXT_VECTOR.pack(
        on=1.0, viscous=theta[4:7] if lab else (0.0, 0.0, 0.0),
        coulomb=theta[7:10] if lab else (0.0, 0.0, 0.0), coulomb_velocity=COULOMB_VELOCITY,
        rotor_lag=float(theta[10]) if lab else 0.0, force_low=-math.inf, force_high=math.inf,
        roll_stops=(0.0, 0.0, 0.0), pitch_stops=(0.0, 0.0, 0.0), restitution=0.0,
        gyroscopic=1.0 if lab else 0.0,
    )  # fmt: skip


class Model:
    """The output-error problem on one ``Data``: parameters z = [θ (globals), offsets
    (R, 2: ε and θ encoders), x0 (C, 6)], residuals (n·3,) weighted by 1/σ per axis."""

    def __init__(self, data: Data, model: str, n_records: int, sigma, substeps: int, dt: float):
        from .replay import replay_batch

        self.data, self.model, self.R = data, model, n_records
        self.ng = len(IDEAL_NAMES if model == "ideal" else LAB_NAMES)
        self.C = data.clips
        self.w = 1.0 / np.asarray(sigma, float)
        self.substeps, self.dt = substeps, dt
        self._batch = replay_batch
        self._cache: tuple[bytes, np.ndarray] | None = None
        self.rows = data.clip_rows()

    @property
    def size(self) -> int:
        return self.ng + 2 * self.R + 6 * self.C

    def unpack(self, z):
        ng, R = self.ng, self.R
        return z[:ng], z[ng : ng + 2 * R].reshape(R, 2), z[ng + 2 * R :].reshape(self.C, 6)

    def simulate(self, thetas, X0s) -> np.ndarray:
        """Angles (B, n, 3) for B parameter sets ``thetas`` (B, ng) and initial states X0s."""
        d = self.data
        B = len(thetas)
        P = np.array([plant_vector(t) for t in thetas])
        EXT = np.array([extension_vector(t, self.model) for t in thetas])
        out = np.empty((B, d.u.shape[0], 3))
        self._batch(P, EXT, d.u, d.segment_start, d.clip_of, d.clip_start,
                    np.ascontiguousarray(X0s), self.substeps, self.dt, out)  # fmt: skip
        return out

    def predict(self, z) -> np.ndarray:
        theta, off, x0 = self.unpack(z)
        yhat = self.simulate(theta[None], x0[None])[0]
        return self._offset(yhat, off)

    def _offset(self, yhat, off):
        rec = self.data.record_of
        yhat = yhat.copy()
        yhat[..., 0] += off[rec, 0]
        yhat[..., 2] += off[rec, 1]
        return yhat

    def residuals(self, z) -> np.ndarray:
        key = z.tobytes()
        if self._cache is not None and self._cache[0] == key:
            return self._cache[1]
        r = ((self.data.y - self.predict(z)) * self.w).ravel()
        r = np.where(np.isfinite(r), r, 1e6)
        self._cache = (key, r)
        return r

    def steps(self, z) -> np.ndarray:
        """Forward-difference steps of every parameter."""
        h = np.full(z.size, 1e-6)
        h[: self.ng] = 1e-6 * np.maximum(np.abs(z[: self.ng]), 1e-3)
        return h

    def jacobian(self, z, globals_only: bool = False):
        """∂r/∂z (n·3, size) as a sparse CSR matrix (the initial states of a clip reach only
        its own rows); with ``globals_only`` only the initial-state columns (θ and the
        offsets held)."""
        theta, off, x0 = self.unpack(z)
        h = self.steps(z)
        ng, n, R = self.ng, self.data.u.shape[0], self.R
        sets, X0s = [theta], [x0]
        if not globals_only:
            for j in range(ng):
                t = theta.copy()
                t[j] += h[j]
                sets.append(t)
                X0s.append(x0)
        hx = h[ng + 2 * R :].reshape(self.C, 6)
        for j in range(6):
            xj = x0.copy()
            xj[:, j] += hx[:, j]
            sets.append(theta)
            X0s.append(xj)
        sims = self.simulate(np.array(sets), np.array(X0s))
        base, w = sims[0], self.w
        rows3 = np.arange(3 * n)
        data, rows, cols = [], [], []
        first = 0 if globals_only else ng + 2 * R
        col = 1
        if not globals_only:
            for j in range(ng):
                data.append((-(sims[col] - base) * w / h[j]).ravel())
                rows.append(rows3)
                cols.append(np.full(3 * n, j))
                col += 1
            k = np.arange(n)
            for axis, shift in ((0, 0), (2, 1)):
                data.append(np.full(n, -w[axis]))
                rows.append(3 * k + axis)
                cols.append(ng + 2 * self.data.record_of + shift)
        clip = np.repeat(self.data.clip_of, 3)
        for j in range(6):
            step = np.repeat(hx[self.data.clip_of, j], 3)
            data.append((-(sims[col] - base) * w).ravel() / step)
            rows.append(rows3)
            cols.append(first + 6 * clip + j)
            col += 1
        values = np.concatenate(data)
        values[~np.isfinite(values)] = 0.0
        size = 6 * self.C if globals_only else self.size
        return scipy.sparse.csr_matrix(
            (values, (np.concatenate(rows), np.concatenate(cols))), shape=(3 * n, size)
        )


# ---------------------------------------------------------------- stage 1: equation error


def _derivatives(y, dt, window):
    """Savitzky–Golay value, first and second derivative of y (m, 3)."""
    wl = min(window, y.shape[0] - (1 - y.shape[0] % 2))
    wl = max(5, wl if wl % 2 else wl - 1)
    return [scipy.signal.savgol_filter(y, wl, 3, deriv=k, delta=dt, axis=0) for k in range(3)]


def _lagged(u, segment_start, lag, dt):
    """The commanded inputs through a first-order lag τ [s] (exact for a held input)."""
    if lag <= 0:
        return u.copy()
    a = math.exp(-dt / lag)
    out = np.empty_like(u)
    f = u[0]
    for k in range(u.shape[0]):
        if segment_start[k]:
            f = u[k]
        out[k] = f
        f = a * f + (1.0 - a) * u[k]
    return out


def _regress(data: Data, lag, model, dt):
    """Equation-error fit: (θ globals, normalised residual) for one rotor lag."""
    window = max(7, int(round(0.15 / dt)) | 1)
    rows: list[list[np.ndarray]] = [[], [], []]
    cols: list[list[np.ndarray]] = [[], [], []]
    u = _lagged(data.u, data.segment_start, lag, dt)
    starts = [*np.flatnonzero(data.segment_start), data.u.shape[0]]
    lab = model == "lab"
    for a, b in zip(starts[:-1], starts[1:], strict=True):
        if b - a < 2 * window:
            continue
        ang, rate, acc = _derivatives(data.y[a:b], dt, window)
        keep = slice(window // 2, b - a - window // 2)
        e, t = ang[keep, 0], ang[keep, 2]
        de, dp, dth = rate[keep, 0], rate[keep, 1], rate[keep, 2]
        u1, u2 = u[a:b][keep, 0], u[a:b][keep, 1]
        ce, se = np.cos(e), np.sin(e)
        regs = [
            np.column_stack([ce, np.cos(t) * u1]),
            np.column_stack([ce * np.sin(t) * u1]),
            np.column_stack([u2]),
        ]
        targets = [acc[keep, 0], acc[keep, 1], acc[keep, 2]]
        if lab:
            # The gyroscopic form (model.extensions) times cos² ε is linear in the parameters.
            targets[1] = ce**2 * (acc[keep, 1] - 2.0 * (se / ce) * de * dp)
            for i, r in enumerate((de, dp, dth)):
                regs[i] = np.column_stack([regs[i], -r, -np.tanh(r / COULOMB_VELOCITY)])
        for i in range(3):
            # The same Savitzky–Golay smoothing on both sides (the accelerations are smoothed).
            reg = scipy.signal.savgol_filter(regs[i], window, 3, axis=0)
            rows[i].append(reg[window:-window])
            cols[i].append(targets[i][window:-window])
    if not rows[0]:
        raise ConfigError("the training data hold no segment long enough to fit")
    coef, score = [], 0.0
    for i in range(3):
        A, b = np.vstack(rows[i]), np.concatenate(cols[i])
        c, *_ = np.linalg.lstsq(A, b, rcond=None)
        res = b - A @ c
        score += float(np.mean(res**2) / max(np.var(b), 1e-30))
        coef.append(c)
    (c_e, c_p, c_t) = coef
    g_e, g_p, g_t = c_e[1], c_p[0], c_t[0]
    theta = [1.0 / g_e, c_e[0] / g_e, 1.0 / g_p, 1.0 / g_t]
    if lab:
        theta += [c_e[2] / g_e, c_p[1] / g_p, c_t[1] / g_t,
                  c_e[3] / g_e, c_p[2] / g_p, c_t[2] / g_t, lag]  # fmt: skip
    return np.array(theta), score


# ---------------------------------------------------------------- helpers


def _noise_level(y: np.ndarray) -> np.ndarray:
    """Per axis, the white-noise level of y (n, 3) from its third differences [rad]."""
    d3 = np.diff(y, 3, axis=0)
    return np.maximum(np.sqrt(np.mean(d3**2, axis=0) / 20.0), 1e-5)


def _initial_states(data: Data, dt: float) -> np.ndarray:
    """Each clip's initial state from Savitzky–Golay angles and rates at its first sample."""
    window = max(7, int(round(0.1 / dt)) | 1)
    x0 = np.zeros((data.clips, 6))
    for c, rows in enumerate(data.clip_rows()):
        y = data.y[rows[: max(3 * window, 3)]]
        if y.shape[0] < 7:
            x0[c, :3] = data.y[rows[0]]
            continue
        ang, rate, _ = _derivatives(y, dt, window)
        x0[c, :3], x0[c, 3:] = ang[0], rate[0]
    return x0


def _bounds(model: Model):
    lo = np.full(model.size, -np.inf)
    hi = np.full(model.size, np.inf)
    for i in (0, 2, 3):
        lo[i] = 1e-6
    if model.model == "lab":
        lo[4:10] = 0.0
        lo[10], hi[10] = 0.0, 0.5
    return lo, hi


#: Largest dense Jacobian [entries] solved exactly (SVD); beyond, LSMR on the sparse one.
DENSE = 15_000_000


def _solve(model: Model, z0, max_nfev, loss="linear"):
    lo, hi = _bounds(model)
    finite_lo, finite_hi = np.isfinite(lo), np.isfinite(hi)
    inside_lo, inside_hi = lo.copy(), hi.copy()
    inside_lo[finite_lo] += 1e-9 * (np.abs(lo[finite_lo]) + 1e-3)
    inside_hi[finite_hi] -= 1e-9 * (np.abs(hi[finite_hi]) + 1e-3)
    z0 = np.clip(z0, inside_lo, inside_hi)
    dense = 3 * model.data.u.shape[0] * model.size <= DENSE

    def jac(z):
        J = model.jacobian(z)
        return J.toarray() if dense else J

    sol = scipy.optimize.least_squares(
        model.residuals, z0, jac=jac, bounds=(lo, hi), method="trf",
        loss=loss, f_scale=3.0, x_scale="jac", max_nfev=max_nfev,
        tr_solver="exact" if dense else "lsmr",
        ftol=1e-10, xtol=1e-10, gtol=1e-10,
    )  # fmt: skip
    return sol


def fit_percent(y: np.ndarray, yhat: np.ndarray) -> dict[str, float]:
    """MATLAB ``compare`` fit per axis: 100 (1 − ‖y − ŷ‖ / ‖y − ȳ‖) [%]."""
    out = {}
    for i, a in enumerate(AXES):
        den = np.linalg.norm(y[:, i] - y[:, i].mean())
        out[a] = (
            float(100.0 * (1.0 - np.linalg.norm(y[:, i] - yhat[:, i]) / den))
            if den > 0
            else float("nan")
        )
    return out


def whiteness(res: np.ndarray, rows: list[np.ndarray], lags: int = WHITENESS_LAGS) -> dict:
    """Per axis: the residuals' normalised autocorrelation at lags 1..``lags`` (pooled over
    clips), its largest magnitude, the 99 % bound 2.58/√N of white noise and the fraction
    of lags within it."""
    out = {}
    for i, a in enumerate(AXES):
        num = np.zeros(lags + 1)
        count = 0
        for r in rows:
            e = res[r, i] - res[r, i].mean()
            count += e.size
            for k in range(min(lags + 1, e.size)):
                num[k] += float(e[k:] @ e[: e.size - k])
        rho = num[1:] / num[0] if num[0] > 0 else np.zeros(lags)
        bound = 2.58 / math.sqrt(max(count, 1))
        out[a] = {
            "max_abs_autocorrelation": float(np.max(np.abs(rho))),
            "bound": bound,
            "within_bound": float(np.mean(np.abs(rho) <= bound)),
            "white": bool(np.all(np.abs(rho) <= bound)),
        }
    return out


def _covariance(model: Model, z, res_w):
    """Covariance of [θ, offsets] with the clips' initial states profiled out: the
    Newey–West sandwich A⁻¹ B A⁻¹ over each clip's residual series per axis."""
    J = model.jacobian(z).toarray()
    k = model.ng + 2 * model.R
    n = model.data.u.shape[0]
    Jk = J[:, :k].reshape(n, 3, k)
    Jn = J[:, k:].reshape(n, 3, -1)
    r = res_w.reshape(n, 3)
    perp = np.empty_like(Jk)
    for c, rows in enumerate(model.rows):
        a = Jn[rows][:, :, 6 * c : 6 * c + 6].reshape(-1, 6)
        b = Jk[rows].reshape(-1, k)
        coef, *_ = np.linalg.lstsq(a, b, rcond=None)
        perp[rows] = (b - a @ coef).reshape(len(rows), 3, k)
    A = np.einsum("nai,naj->ij", perp, perp)
    L = max(1, int(round(HAC_WINDOW / model.dt)))
    B = np.zeros((k, k))
    for rows in model.rows:
        for ax in range(3):
            g = perp[rows, ax, :] * r[rows, ax][:, None]
            B += g.T @ g
            for lag in range(1, min(L, len(rows) - 1) + 1):
                w = 1.0 - lag / (L + 1.0)
                c = g[lag:].T @ g[:-lag]
                B += w * (c + c.T)
    Ainv = np.linalg.pinv(A)
    dof = max(res_w.size - model.size, 1)
    scale = res_w.size / dof
    return scale * Ainv @ B @ Ainv, Ainv * float(res_w @ res_w) / dof


def _excitation(records: list[Record], segments: list[Segment], names):
    """A ConfigError naming the lumped parameters that nothing in the records excites."""
    u = np.concatenate([records[s.record].u[s.start : s.stop] for s in segments])
    y = np.concatenate([records[s.record].y[s.start : s.stop] for s in segments])
    spread = np.ptp(y, axis=0)
    u_sd = np.std(u, axis=0)
    dead = []
    if u_sd[0] < 1e-6 and spread[0] < 1e-3:
        dead.append(("P_eps_J", "u1 is constant and ε does not move"))
    if u_sd[1] < 1e-6 and spread[2] < 1e-3:
        dead.append(("P_theta", "u2 is constant and θ does not move"))
    if np.max(np.abs(np.sin(y[:, 2]) * u[:, 0])) < 1e-6 or spread[1] < 1e-3:
        dead.append(("P_psi", "the yaw is never driven (sin θ · u1 = 0) or ψ does not move"))
    if dead:
        what = "; ".join(f"{n}: {why}" for n, why in dead)
        lab = ", and the friction of those axes" if "viscous_eps" in names else ""
        raise ConfigError(
            f"the records do not excite {[n for n, _ in dead]}{lab} ({what}); record an "
            f"experiment that moves every axis (heli3dof excite)"
        )


# ---------------------------------------------------------------- the fit


@dataclass
class FitOutcome:
    """What ``fit`` found (``Identification`` wraps it)."""

    options: Options
    names: tuple[str, ...]
    estimate: np.ndarray
    covariance: np.ndarray
    covariance_white: np.ndarray
    offsets: np.ndarray
    offset_stderr: np.ndarray
    delay: int
    dt: float
    sigma: np.ndarray
    fit_train: dict
    fit_holdout: dict | None
    whiteness: dict
    records: list[str]
    samples: dict
    seconds: float
    evaluations: int
    train: Data
    train_pred: np.ndarray
    holdout: Data | None
    holdout_pred: np.ndarray | None
    screening: dict
    stages: dict


def _clips_to_keep(m: Model, z):
    """Clips whose residual RMS (any axis, in units of that axis's median clip or
    ``OUTLIER_FLOOR``) is below ``OUTLIER_CLIP``; and each clip's worst ratio."""
    res = m.data.y - m.predict(z)
    rms = np.array([np.sqrt(np.mean(res[r] ** 2, axis=0)) for r in m.rows])
    ratio = np.max(rms / np.maximum(np.median(rms, axis=0), OUTLIER_FLOOR), axis=1)
    keep = ratio < OUTLIER_CLIP
    if keep.sum() < max(2, keep.size // 2):  # not outliers but a model that does not fit
        keep[:] = True
    return keep, ratio


def _log_likelihood(m: Model, z) -> float:
    """Σ over axes of log mean r² (Gaussian, each axis's level estimated): lower is better."""
    res = m.data.y - m.predict(z)
    return float(np.sum(np.log(np.mean(res**2, axis=0))))


def _fit_states(m: Model, fixed, x0, max_nfev):
    """The clips' initial states (C, 6) fitted with θ and the offsets ``fixed``."""

    def res(x):
        return m.residuals(np.concatenate([fixed, x]))

    dense = 3 * m.data.u.shape[0] * 6 * m.C <= DENSE

    def jac(x):
        J = m.jacobian(np.concatenate([fixed, x]), globals_only=True)
        return J.toarray() if dense else J

    solver = "exact" if dense else "lsmr"
    sol = scipy.optimize.least_squares(res, x0.ravel(), jac=jac, method="trf", x_scale="jac",
                                       max_nfev=max_nfev, tr_solver=solver)  # fmt: skip
    return sol.x, sol.nfev


def _holdout_fit(model_kind, data, records, theta, offsets, sigma, opts, dt):
    """Held-out predictions: parameters fixed, each clip's initial state fitted."""
    m = Model(data, model_kind, len(records), sigma, opts.substeps, dt)
    x0 = _initial_states(data, dt)
    first = data.record_of[data.clip_start]
    x0[:, 0] -= offsets[first, 0]
    x0[:, 2] -= offsets[first, 1]
    fixed = np.concatenate([theta, offsets.ravel()])
    x, _ = _fit_states(m, fixed, x0, 20)
    return m.predict(np.concatenate([fixed, x]))


def fit(records: list[Record], options: Options = Options()) -> FitOutcome:
    """Fit ``options.model`` to ``records`` (module docstring); warnings say what the data
    leave out or do not pin."""
    start = time.perf_counter()
    dt = records[0].dt
    segments = usable(records)
    names = options.names
    _excitation(records, segments, names)
    clip_samples = max(20, int(round(options.clip / dt)))
    delays = DELAYS if options.delay is None else (options.delay,)
    lag0 = INITIAL_LAG if options.model == "lab" else 0.0
    table, screened, evaluations = {}, [], 0
    sigma = np.median(
        np.stack([_noise_level(records[s.record].y[s.start : s.stop]) for s in segments]), axis=0
    )
    for d in delays:
        train, hold = _split(records, segments, d, options.holdout, clip_samples)
        if train is None:
            continue
        theta0, _ = _regress(train, lag0, options.model, dt)
        if options.model == "lab":
            theta0[4:10] = np.maximum(theta0[4:10], 0.0)
        if not (theta0[0] > 0 and theta0[2] > 0 and theta0[3] > 0):
            raise ConfigError(
                f"the equation-error fit gives non-physical lumped parameters "
                f"{np.round(theta0[:4], 6).tolist()} (a non-positive inertia ratio): the "
                f"records do not excite the plant enough"
            )
        # Screen the delay on the first clips: the initial states, then a short fit of all.
        head = train.head(SCREEN_CLIPS)
        m = Model(head, options.model, len(records), sigma, options.substeps, dt)
        fixed = np.concatenate([theta0, np.zeros(2 * len(records))])
        x0, nfev = _fit_states(m, fixed, _initial_states(head, dt), SCREEN_NFEV)
        sol = _solve(m, np.concatenate([fixed, x0]), SCREEN_NFEV)
        evaluations += nfev + sol.nfev
        table[f"delay={d}"] = _log_likelihood(m, sol.x)
        screened.append((table[f"delay={d}"], d, train, hold, sol.x[: fixed.size]))
    if not screened:
        raise ConfigError("the records are too short to fit (after the held-out part)")
    _, delay, train, hold, start_params = min(screened, key=lambda c: c[0])
    stages = {"screen": (evaluations, time.perf_counter() - start)}

    def fit_at(d, params, nfev, clips=None):
        """(log-likelihood, delay, model, solution, train, holdout) at delay ``d`` from the
        parameters ``params`` (θ and offsets): initial states first, then everything; on the
        first ``clips`` clips only if given."""
        tr, ho = _split(records, segments, d, options.holdout, clip_samples)
        if clips is not None:
            tr = tr.head(clips)
        mm = Model(tr, options.model, len(records), sigma, options.substeps, dt)
        x, n1 = _fit_states(mm, params, _initial_states(tr, dt), SCREEN_NFEV)
        so = _solve(mm, np.concatenate([params, x]), nfev)
        return _log_likelihood(mm, so.x), d, mm, so, tr, ho, n1 + so.nfev

    current = fit_at(delay, start_params, options.max_nfev)
    evaluations += current[-1]
    tried = {delay}
    # The delay's neighbours from the converged parameters: a better one takes over.
    while True:
        params = current[3].x[: current[2].ng + 2 * current[2].R]
        moves = []
        for nb in (current[1] - 1, current[1] + 1):
            if nb in delays and nb not in tried and nb >= 0:
                tried.add(nb)
                start_nb = params.copy()
                if options.model == "lab":  # the lag had absorbed the sample of delay
                    start_nb[10] = max(params[10] - (nb - current[1]) * dt, 0.2 * params[10])
                moves.append(fit_at(nb, start_nb, NEIGHBOUR_NFEV, NEIGHBOUR_CLIPS))
                evaluations += moves[-1][-1]
                table[f"delay={nb} (from the fit)"] = moves[-1][0]
        # The current fit's likelihood on the same first clips.
        rows = current[2].data.clip_of < NEIGHBOUR_CLIPS
        res = (current[2].data.y - current[2].predict(current[3].x))[rows]
        here = float(np.sum(np.log(np.mean(res**2, axis=0))))
        table[f"delay={current[1]} (the fit)"] = here
        better = [c for c in moves if c[0] < here]
        if not better:
            break
        best_move = min(better, key=lambda c: c[0])
        params = best_move[3].x[: best_move[2].ng + 2 * best_move[2].R]
        current = fit_at(best_move[1], params, options.max_nfev)
        evaluations += current[-1]
    _, delay, m, sol, train, hold, _ = current
    stages["fit"] = (evaluations, time.perf_counter() - start)
    # Clips the model cannot follow (an arm on a stop, a bump) are left out, said, refitted.
    keep, level = _clips_to_keep(m, sol.x)
    if not keep.all():
        for c in np.flatnonzero(~keep):
            rows = train.clip_rows()[c]
            name = records[int(train.record_of[rows[0]])].name
            warn(f"record {name!r}: the clip t = {train.t[rows[0]]:.2f}–"
                 f"{train.t[rows[-1]]:.2f} s is left out: its residual is {level[c]:.0f}× "
                 f"the typical clip's (a joint stop, a bump?)")  # fmt: skip
        theta_off = sol.x[: m.ng + 2 * m.R]
        x0 = m.unpack(sol.x)[2][keep]
        train = train.subset(keep)
        m = Model(train, options.model, len(records), sigma, options.substeps, dt)
        sol = _solve(m, np.concatenate([theta_off, x0.ravel()]), options.max_nfev)
        evaluations += sol.nfev
    # Re-weight by the residuals' own level per axis, then polish.
    for _ in range(2):
        res = train.y - m.predict(sol.x)
        sigma = np.maximum(np.sqrt(np.mean(res**2, axis=0)), 1e-6)
        m = Model(train, options.model, len(records), sigma, options.substeps, dt)
        sol = _solve(m, sol.x, max(5, options.max_nfev // 4), loss="soft_l1")
        evaluations += sol.nfev
    stages["polish"] = (sol.nfev, time.perf_counter() - start)
    z = sol.x
    theta, offsets, _ = m.unpack(z)
    res_w = m.residuals(z)
    cov, cov_white = _covariance(m, z, res_w)
    ng = m.ng
    pred = m.predict(z)
    res = train.y - pred
    hold_pred = None
    fit_hold = None
    if hold is not None:
        hold_pred = _holdout_fit(options.model, hold, records, theta, offsets, sigma, options, dt)
        fit_hold = fit_percent(hold.y, hold_pred)
    se_off = np.sqrt(np.clip(np.diag(cov)[ng:], 0, None)).reshape(-1, 2)
    return FitOutcome(
        options=options, names=names, estimate=theta.copy(), covariance=cov[:ng, :ng],
        covariance_white=cov_white[:ng, :ng], offsets=offsets.copy(), offset_stderr=se_off,
        delay=delay, dt=dt, sigma=sigma, fit_train=fit_percent(train.y, pred),
        fit_holdout=fit_hold, whiteness=whiteness(res, train.clip_rows()),
        records=[r.name for r in records],
        samples={"train": int(train.y.shape[0]), "holdout": int(hold.y.shape[0]) if hold else 0},
        seconds=time.perf_counter() - start, evaluations=evaluations, train=train,
        train_pred=pred, holdout=hold, holdout_pred=hold_pred, screening=table, stages=stages,
    )  # fmt: skip
