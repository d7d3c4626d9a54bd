"""SPDL: Self-Paced Deep Reinforcement Learning (Klink et al., NeurIPS 2020; JMLR 2021), the
self-paced update of psclklnk/currot (``deep_sprl/teachers/spl/self_paced_teacher_v2.py``).

The teacher samples tasks from a Gaussian ``p = N(mu, L L^T)`` (restricted to the task space by
rejection, up to 100 redraws, then, as in the reference, uniform in the space when the
mean is inside it, else clipping). Every ``update_interval`` episodes it takes the
tasks ``c_i`` it proposed since the last update and their values ``v_i`` and solves, with
importance weights ``w_i(p) = p(c_i) / p_old(c_i)`` and ``J(p) = mean_i w_i(p) v_i``:

* while the expected performance has never reached ``delta`` (``success_threshold``):
  ``max_p J(p)`` subject to ``KL(p_old || p) <= max_kl`` (the trust region);
* from the first update where ``J(p_old) >= delta`` on: ``min_p KL(p || target)`` subject to
  ``KL(p_old || p) <= max_kl`` and ``J(p) >= delta``: the distribution moves towards the
  target distribution as fast as the trust region allows while keeping the performance.

As in the reference, a solution is kept only if it improves the objective, respects the
bounds on the standard deviations and (in the second phase) does not lose the performance
(both old and new ``J`` below ``0.95 delta`` keeps the old distribution); here it must also
respect the trust region (to 0.1%). :attr:`SPDL.rejections` counts the kept-old updates by
reason. When ``kl_threshold`` is set and ``KL(p || target) > kl_threshold``, the
log-diagonal of ``L`` is bounded below by ``log(std_lower_bound)`` (the start point clipped
to it; which phase runs is decided at that start point, as in the reference).

**Values.** With a value function (:meth:`SPDL.set_value_fn` ``(student.value,
unit=student.value_unit)``, called on the buffered tasks at update time: a critic's estimate
at each task's initial observation, as in TeachMyAgent's and spdl's value estimator), the
values are the student's estimates; without one, or with ``use_value_fn=False``, the
episodic returns observed on those tasks (a one-sample Monte-Carlo estimate, what currot's
``SelfPacedWrapper`` passes: each episode's discounted return).
:attr:`SPDL.value_source` (also in the state and the snapshot) says which was used by the last
update, ``n_value_fn_updates`` / ``n_monte_carlo_updates`` how often each.

**Differences from the reference** (see docs/teachers.md): the optimiser is scipy's SLSQP
with analytic gradients, in rescaled coordinates (see :func:`_slsqp`; the reference:
trust-constr with torch autograd; same problem and constraints, 10-100x cheaper; in the raw
parameters SLSQP failed on most updates against a narrow target: issue 17's stall);
``KL(p || target)`` is exact for a Gaussian target (the reference always estimates it from
1000 samples each of ``p_old`` and the target, as here for mixture targets, also in
:meth:`SPDL.target_kl`); a sample-set target is replaced by its moment-matched Gaussian.
Defaults: ``max_kl=0.25`` and ``update_interval=20`` (``KL_EPS`` and ``EP_PER_UPDATE`` of
``deep_sprl/experiments/point_mass_2d_experiment.py``); ``std_lower_bound`` and
``kl_threshold`` unset (the class defaults of ``self_paced_teacher_v2.py``).

Knowledge (TeachMyAgent's levels): *high* gives ``initial_distribution`` and
``target_distribution``; *no* uses TeachMyAgent's defaults, ``initial_distribution="random"``
(mean uniform in the space, std 10% of each range) and ``target_distribution="wide"``
(centred, std range / 4). ``success_threshold`` (delta) is always needed.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
from gymnasium import spaces
from scipy.linalg import solve_triangular
from scipy.optimize import minimize

from teacher_student_env.checks import check_choice, check_float, check_int, check_vector
from teacher_student_env.distributions import GaussianMixture, TaskDistribution, as_distribution
from teacher_student_env.teacher import Teacher
from teacher_student_env.threads import single_threaded

from ._knowledge import CurriculumKnowledgeMixin
from ._value_fn import ValueFnMixin

__all__ = ["SPDL"]

_LOG_2PI = math.log(2.0 * math.pi)
_KL_SAMPLES = 1000
#: why an update kept the old distribution (:attr:`SPDL.rejections`)
_REJECTIONS = ("optimiser_error", "trust_region", "std_bound", "performance_loss",
               "no_improvement")


class _Gauss:
    """A Gaussian in the optimiser's parameters ``x = [mu (d), log diag L (d), tril L (m)]``."""

    def __init__(self, x: np.ndarray, d: int) -> None:
        self.d = d
        self.x = x
        self.mu = x[:d]
        L = np.zeros((d, d))
        L[np.diag_indices(d)] = np.exp(x[d : 2 * d])
        rows, cols = np.tril_indices(d, -1)
        L[rows, cols] = x[2 * d :]
        self.L = L
        self.log_det = 2.0 * float(np.sum(x[d : 2 * d]))

    @staticmethod
    def pack(mu: np.ndarray, L: np.ndarray) -> np.ndarray:
        d = mu.shape[0]
        rows, cols = np.tril_indices(d, -1)
        return np.concatenate([mu, np.log(np.diag(L)), L[rows, cols]])

    def cov(self) -> np.ndarray:
        return self.L @ self.L.T

    def z(self, c: np.ndarray) -> np.ndarray:
        return solve_triangular(self.L, (c - self.mu).T, lower=True, check_finite=False).T

    def logpdf(self, c: np.ndarray, z: np.ndarray | None = None) -> np.ndarray:
        z = self.z(c) if z is None else z
        return -0.5 * np.sum(z * z, axis=1) - 0.5 * self.log_det - 0.5 * self.d * _LOG_2PI

    def grad_weighted(self, z: np.ndarray, a: np.ndarray) -> np.ndarray:
        """``sum_i a_i grad_x log p(c_i)`` from the whitened points ``z`` ``(n, d)``."""
        d = self.d
        g_mu = solve_triangular(self.L.T, z.T @ a, lower=False, check_finite=False)
        m = (z * a[:, None]).T @ z - float(np.sum(a)) * np.eye(d)
        g_L = solve_triangular(self.L.T, m, lower=False, check_finite=False)
        return self._pack_grad(g_mu, g_L)

    def _pack_grad(self, g_mu: np.ndarray, g_L: np.ndarray) -> np.ndarray:
        d = self.d
        rows, cols = np.tril_indices(d, -1)
        return np.concatenate([g_mu, np.diag(g_L) * np.diag(self.L), g_L[rows, cols]])

    def kl_from(self, mu_o: np.ndarray, cov_o: np.ndarray, logdet_o: float) -> tuple[float, np.ndarray]:
        """``KL(old || self)`` and its gradient in ``self``'s parameters."""
        d = self.d
        Linv = solve_triangular(self.L, np.eye(d), lower=True, check_finite=False)
        P = Linv.T @ Linv
        delta = self.mu - mu_o
        kl = 0.5 * (float(np.sum(P * cov_o)) + float(delta @ P @ delta) - d + self.log_det - logdet_o)
        M = cov_o + np.outer(delta, delta)
        G = P - P @ M @ P  # 2 dKL/dSigma
        return kl, self._pack_grad(P @ delta, G @ self.L)

    def kl_to(self, mu_t: np.ndarray, P_t: np.ndarray, logdet_t: float) -> tuple[float, np.ndarray]:
        """``KL(self || target)`` (a Gaussian, precision ``P_t``) and its gradient."""
        d = self.d
        S = self.cov()
        delta = mu_t - self.mu
        kl = 0.5 * (float(np.sum(P_t * S)) + float(delta @ P_t @ delta) - d + logdet_t - self.log_det)
        Linv = solve_triangular(self.L, np.eye(d), lower=True, check_finite=False)
        g_L = P_t @ self.L - Linv.T
        return kl, self._pack_grad(-P_t @ delta, g_L)


class SPDL(CurriculumKnowledgeMixin, ValueFnMixin, Teacher):
    """Self-Paced Deep RL (source: psclklnk/currot deep_sprl/teachers/spl/self_paced_teacher_v2.py;
    defaults from deep_sprl/experiments/point_mass_2d_experiment.py).

    Parameters
    ----------
    task_space: bounded 1-D Box, shape ``(d,)``.
    seed: seed of the teacher's generator.
    return_bounds: optional ``(lo, hi)`` return scaling (values and ``success_threshold`` are
        scaled alike).
    initial_distribution: the starting task distribution: a distribution (or its dict; a
        mixture or sample set is replaced by its moment-matched Gaussian), or ``"random"``.
        Required.
    target_distribution: the distribution to reach: a distribution (or its dict), or
        ``"wide"``. Required.
    success_threshold: delta, the expected raw return (or value) the student must reach under
        the task distribution before it moves to the target (currot's ``perf_lb``, ``DELTA``).
        Required.
    update_interval: episodes between updates, >= 2 (20, currot's ``EP_PER_UPDATE``).
    max_kl: trust region ``KL(p_old || p) <= max_kl``, > 0 (0.25).
    std_lower_bound: optional per-dimension lower bound (> 0, task units) on the standard
        deviations, active while ``KL(p || target) > kl_threshold``; give both or neither.
    kl_threshold: see ``std_lower_bound``.
    use_value_fn: use ``value_fn`` when one is set (True), or always the observed returns
        (False: currot's ``SelfPacedWrapper``).
    success_threshold_unit: the unit of ``success_threshold``, ``"undiscounted"`` (a raw
        return, the default) or ``"discounted(gamma=g)"`` (currot's point mass: 0.95). J is
        compared with delta only in one unit (:meth:`compared_units`): a critic's discounted
        values against an undiscounted delta raise a ValueError naming both.
    """

    name = "spdl"

    knowledge_help = ("the initial and target task distributions (distributions or their dicts; "
                      "'random' and 'wide' for TeachMyAgent's no-knowledge defaults) and "
                      "success_threshold, the expected raw return to reach before moving to the target")

    def __init__(
        self,
        task_space: spaces.Box,
        *,
        update_interval: int = 20,
        max_kl: float = 0.25,
        std_lower_bound: Any = None,
        kl_threshold: float | None = None,
        use_value_fn: bool = True,
        **hyperparameters: Any,
    ) -> None:
        # seed, return_bounds and the knowledge (success_threshold, initial_distribution,
        # target_distribution, success_threshold_unit) are declared by the bases
        super().__init__(task_space, **hyperparameters)
        d = self.task_space.shape[0]
        initial_distribution, target_distribution = self._initial_arg, self._target_arg
        self.update_interval = check_int("update_interval", update_interval, 2)
        self.max_kl = check_float("max_kl", max_kl, 0.0, lo_open=True)
        if not isinstance(use_value_fn, (bool, np.bool_)):
            raise TypeError(f"use_value_fn must be a bool; got {type(use_value_fn).__name__}")
        self.use_value_fn = bool(use_value_fn)
        if (std_lower_bound is None) != (kl_threshold is None):
            raise ValueError("std_lower_bound and kl_threshold must be given together (or neither)")
        if std_lower_bound is not None:
            lb = check_vector("std_lower_bound", std_lower_bound, d)
            if any(v <= 0 for v in lb):
                raise ValueError(f"std_lower_bound must be > 0; got {list(lb)}")
            self.std_lower_bound = std_lower_bound if np.ndim(std_lower_bound) == 0 else list(lb)
            self.kl_threshold = check_float("kl_threshold", kl_threshold, 0.0)
            self._log_std_lb = np.log(np.asarray(lb))
        else:
            self.std_lower_bound = None
            self.kl_threshold = None
            self._log_std_lb = None
        # knowledge
        if isinstance(initial_distribution, str):
            check_choice("initial_distribution", initial_distribution, ("random",))
            self.initial_distribution = "random"
            init = GaussianMixture.random_subspace(self.task_space, self.rng)
        else:
            init = as_distribution(initial_distribution, self.task_space, "initial_distribution")
            self.initial_distribution = init.to_dict()
        if isinstance(target_distribution, str):
            check_choice("target_distribution", target_distribution, ("wide",))
            self.target_distribution = "wide"
            target: TaskDistribution = GaussianMixture.wide(self.task_space)
        else:
            target = as_distribution(target_distribution, self.task_space, "target_distribution")
            self.target_distribution = target.to_dict()
        self._target_dist = target
        self._target_gauss = None
        self._kl_std_normals = np.random.default_rng(0).standard_normal((_KL_SAMPLES, d))
        self._kl_target_samples: tuple[np.ndarray, np.ndarray] | None = None
        if isinstance(target, GaussianMixture) and target.n_components > 1:
            s2 = target.sample_unrestricted(_KL_SAMPLES, np.random.default_rng(1))
            self._kl_target_samples = (s2, target.log_density_unrestricted(s2))
        if not isinstance(target, GaussianMixture) or target.n_components == 1:
            mu_t, cov_t = target.mean(), _floor_cov(target.covariance(), self.task_space)
            L_t = np.linalg.cholesky(cov_t)
            Linv_t = solve_triangular(L_t, np.eye(d), lower=True)
            self._target_gauss = (mu_t, Linv_t.T @ Linv_t, 2.0 * float(np.sum(np.log(np.diag(L_t)))))
        mu0, cov0 = init.mean(), _floor_cov(init.covariance(), self.task_space)
        self._x = _Gauss.pack(mu0, np.linalg.cholesky(cov0))
        self._delta = float(self.scale_return(self.success_threshold))
        self._tasks = np.empty((self.update_interval, d))
        self._returns = np.empty(self.update_interval)
        self._n_buf = 0
        self._perf_reached = False
        self._n_iterations = 0
        self._n_accepted = 0
        self._rejections = dict.fromkeys(_REJECTIONS, 0)
        self._last_outcome = "none"
        self._n_vf = 0
        self._n_mc = 0
        self._value_source = "none"
        self._last_perf = float("nan")
        self.value_fn = None  # see ValueFnMixin

    def compared_units(self) -> dict[str, str]:
        """J's unit (the critic's values when they are used, else the returns') and delta's.
        A value function without a declared unit is refused by :meth:`set_value_fn`."""
        if self.use_value_fn and self.value_fn is not None:
            j = ("J (the student's values)", self._declared_value_unit())
        else:
            j = ("J (the observed returns)", self.returns_unit)
        return {j[0]: j[1], "success_threshold (delta)": self.success_threshold_unit}

    @property
    def value_source(self) -> str:
        """What the last update used: ``"value_fn"``, ``"monte_carlo"`` or ``"none"`` (no
        update yet)."""
        return self._value_source

    # ------------------------------------------------------------------ distribution
    def _gauss(self) -> _Gauss:
        return _Gauss(self._x, self.task_space.shape[0])

    def mean(self) -> np.ndarray:
        """Mean of the current task distribution ``(d,)``."""
        return self._x[: self.task_space.shape[0]].copy()

    def covariance(self) -> np.ndarray:
        """Covariance of the current task distribution ``(d, d)``."""
        return self._gauss().cov()

    def target_kl(self) -> float:
        """``KL(p || target)`` now: exact for a Gaussian target; for a mixture target the
        reference's estimate ``0.5 (KL_1 + KL_2)`` (``target_context_kl`` of
        ``self_paced_teacher_v2.py``) with ``KL_1 = mean log(p / t)`` over 1000 draws of ``p``
        and ``KL_2 = mean (p / t) log(p / t)`` over 1000 draws of the target, both from
        fixed-seed generators (a deterministic function of ``p``). This is the value
        ``kl_threshold`` is compared with."""
        g = self._gauss()
        if self._target_gauss is not None:
            return g.kl_to(*self._target_gauss)[0]
        assert isinstance(self._target_dist, GaussianMixture) and self._kl_target_samples is not None
        c = g.mu + self._kl_std_normals @ g.L.T
        kl1 = float(np.mean(g.logpdf(c) - self._target_dist.log_density_unrestricted(c)))
        s2, lt2 = self._kl_target_samples
        r2 = g.logpdf(s2) - lt2
        kl2 = float(np.mean(np.exp(np.minimum(r2, 50.0)) * r2))
        return 0.5 * (kl1 + kl2)

    # ------------------------------------------------------------------ sampling
    def _draw(self, n: int) -> np.ndarray:
        g = self._gauss()
        low, high = self.task_space.low, self.task_space.high
        out = g.mu + self.rng.standard_normal((n, g.d)) @ g.L.T
        bad = np.flatnonzero(np.any((out < low) | (out > high), axis=1))
        rounds = 0
        while bad.size and rounds < 100:
            out[bad] = g.mu + self.rng.standard_normal((bad.size, g.d)) @ g.L.T
            bad = bad[np.any((out[bad] < low) | (out[bad] > high), axis=1)]
            rounds += 1
        if bad.size:
            # the reference's fallback after 100 failed draws: uniform in the space when the
            # mean lies inside it, else the last draw clipped to the bounds
            if np.all((g.mu >= low) & (g.mu <= high)):
                out[bad] = self.rng.uniform(low, high, (bad.size, g.d))
            else:
                out[bad] = np.clip(out[bad], low, high)
        return out

    def _sample(self) -> np.ndarray:
        return self._draw(1)[0]

    def _sample_many(self, n: int) -> np.ndarray:
        return self._draw(n)

    def sampling_horizon(self) -> int | None:
        """Episodes left before the next update."""
        return self.update_interval - self._n_buf

    # ------------------------------------------------------------------ learning
    def _update(self, task: np.ndarray, episodic_return: float) -> None:
        self._tasks[self._n_buf] = task
        self._returns[self._n_buf] = episodic_return
        self._n_buf += 1
        if self._n_buf == self.update_interval:
            self._self_paced_update()

    def _update_many(self, tasks: np.ndarray, returns: np.ndarray) -> None:
        i, n = 0, tasks.shape[0]
        while i < n:
            take = min(self.update_interval - self._n_buf, n - i)
            self._tasks[self._n_buf : self._n_buf + take] = tasks[i : i + take]
            self._returns[self._n_buf : self._n_buf + take] = returns[i : i + take]
            self._n_buf += take
            i += take
            if self._n_buf == self.update_interval:
                self._self_paced_update()

    def _values(self, tasks: np.ndarray) -> np.ndarray:
        self.check_units()  # J and delta in one unit, or a ValueError naming both
        if self.value_fn is None or not self.use_value_fn:
            self._n_mc += 1
            self._value_source = "monte_carlo"
            return self._returns.copy()
        values = self._scaled_values(tasks)
        self._n_vf += 1
        self._value_source = "value_fn"
        return values

    def _self_paced_update(self) -> None:
        tasks = self._tasks.copy()
        values = self._values(tasks)
        self._n_buf = 0
        self._n_iterations += 1
        with single_threaded():
            self._optimise(tasks, values)

    def _optimise(self, tasks: np.ndarray, values: np.ndarray) -> None:
        d = self.task_space.shape[0]
        old = self._gauss()
        x_old = self._x.copy()
        z_old = old.z(tasks)
        lp_old = old.logpdf(tasks, z_old)
        cov_old = old.cov()
        n = tasks.shape[0]
        max_kl, delta = self.max_kl, self._delta

        @_last_call_cache
        def perf(x: np.ndarray) -> tuple[float, np.ndarray]:
            g = _Gauss(x, d)
            z = g.z(tasks)
            w = np.exp(np.minimum(g.logpdf(tasks, z) - lp_old, 50.0))
            return float(np.mean(w * values)), g.grad_weighted(z, w * values / n)

        @_last_call_cache
        def trust(x: np.ndarray) -> tuple[float, np.ndarray]:
            kl, grad = _Gauss(x, d).kl_from(old.mu, cov_old, old.log_det)
            return max_kl - kl, -grad

        bounds = None
        x0 = x_old.copy()
        if self._log_std_lb is not None and self.kl_threshold is not None \
                and self.target_kl() > self.kl_threshold:
            lb = np.full(x0.shape, -np.inf)
            lb[d : 2 * d] = self._log_std_lb
            bounds = list(zip(lb, np.full(x0.shape, np.inf)))
            x0 = np.maximum(x0, lb)
        perf_old = perf(x_old)[0]
        self._last_perf = perf_old
        cons = [{"type": "ineq", "fun": lambda x: trust(x)[0], "jac": lambda x: trust(x)[1]}]
        # the reference decides the phase on the (possibly std-clipped) start point x0
        if self._perf_reached or perf(x0)[0] >= delta:
            self._perf_reached = True
            objective = self._target_objective(old)
            cons.append({"type": "ineq", "fun": lambda x: perf(x)[0] - delta,
                         "jac": lambda x: perf(x)[1]})
        else:
            def objective(x: np.ndarray) -> tuple[float, np.ndarray]:
                j, g = perf(x)
                return -j, -g
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            try:
                x_new = _slsqp(objective, cons, x0, bounds, np.sqrt(np.diag(cov_old)), max_kl)
            except (ValueError, np.linalg.LinAlgError, FloatingPointError):
                self._reject("optimiser_error")
                return
            if not np.all(np.isfinite(x_new)):
                self._reject("optimiser_error")
                return
            if self._perf_reached and perf_old < 0.95 * delta and perf(x_new)[0] < 0.95 * delta:
                self._reject("performance_loss")
                return
            if trust(x_new)[0] < -1e-3 * max_kl:
                self._reject("trust_region")
                return
            if bounds is not None and not bool(np.all(x_new[d : 2 * d] >= self._log_std_lb - 1e-9)):
                self._reject("std_bound")
                return
            f_new, f_old = objective(x_new)[0], objective(x_old)[0]
        if not (np.isfinite(f_new) and f_new <= f_old):
            self._reject("no_improvement")
            return
        if bounds is not None:
            x_new[d : 2 * d] = np.maximum(x_new[d : 2 * d], self._log_std_lb)
        self._x = x_new
        self._n_accepted += 1
        self._last_outcome = "accepted"

    def _reject(self, reason: str) -> None:
        """Keep the old distribution; count why (see :attr:`rejections`)."""
        self._rejections[reason] += 1
        self._last_outcome = reason

    @property
    def rejections(self) -> dict[str, int]:
        """How many updates kept the old distribution, by reason: ``optimiser_error`` (an
        exception or non-finite result), ``trust_region`` (``KL(p_old || p)`` above
        ``1.001 max_kl``), ``std_bound`` (a std below ``std_lower_bound`` while it is
        active), ``performance_loss`` (old and new ``J`` below ``0.95 delta``) and
        ``no_improvement`` (the objective did not improve)."""
        return dict(self._rejections)

    def _target_objective(self, old: _Gauss) -> Callable[[np.ndarray], tuple[float, np.ndarray]]:
        d = self.task_space.shape[0]
        if self._target_gauss is not None:
            mu_t, P_t, logdet_t = self._target_gauss

            def exact(x: np.ndarray) -> tuple[float, np.ndarray]:
                return _Gauss(x, d).kl_to(mu_t, P_t, logdet_t)
            return exact
        # a mixture target: currot's estimate 0.5 (KL1 + KL2) from samples of p_old and of the
        # target, drawn once per update from the teacher's generator
        target = self._target_dist
        assert isinstance(target, GaussianMixture)
        s1 = old.mu + self.rng.standard_normal((_KL_SAMPLES, d)) @ old.L.T
        s2 = target.sample_unrestricted(_KL_SAMPLES, self.rng)
        lp1_old = old.logpdf(s1)
        lt1 = target.log_density_unrestricted(s1)
        lt2 = target.log_density_unrestricted(s2)

        def estimate(x: np.ndarray) -> tuple[float, np.ndarray]:
            g = _Gauss(x, d)
            z1, z2 = g.z(s1), g.z(s2)
            lp1, lp2 = g.logpdf(s1, z1), g.logpdf(s2, z2)
            w1 = np.exp(np.minimum(lp1 - lp1_old, 50.0))
            w2 = np.exp(np.minimum(lp2 - lt2, 50.0))
            kl = 0.5 * (np.mean(w1 * (lp1 - lt1)) + np.mean(w2 * (lp2 - lt2)))
            a1 = 0.5 * w1 * (lp1 - lt1 + 1.0) / _KL_SAMPLES
            a2 = 0.5 * w2 * (lp2 - lt2 + 1.0) / _KL_SAMPLES
            return float(kl), g.grad_weighted(z1, a1) + g.grad_weighted(z2, a2)
        return estimate

    # ------------------------------------------------------------------ introspection
    def snapshot(self) -> dict[str, Any]:
        """``{"kind": "spdl", "mean": (d,), "covariance": (d, d), "target_kl": float,
        "performance_reached": bool, "last_performance": float (scaled; NaN before the
        first update), "value_source": str, "n_iterations": int, "n_accepted": int,
        "rejections": {reason: int} (see :attr:`rejections`), "last_outcome": "none" (no
        update yet), "accepted" or a rejection reason, "n_updates": int}``."""
        return {
            "kind": self.name,
            "mean": self.mean(),
            "covariance": self.covariance(),
            "target_kl": self.target_kl(),
            "performance_reached": bool(self._perf_reached),
            "last_performance": None if math.isnan(self._last_perf) else float(self._last_perf),
            "value_source": self._value_source,
            "n_iterations": int(self._n_iterations),
            "n_accepted": int(self._n_accepted),
            "rejections": self.rejections,
            "last_outcome": self._last_outcome,
            "n_updates": int(self.n_updates),
        }

    # ------------------------------------------------------------------ state
    _STATE_KEYS = frozenset({"params", "tasks", "returns", "performance_reached", "n_iterations",
                             "n_accepted", "n_value_fn_updates", "n_monte_carlo_updates",
                             "value_source", "last_performance", "rejections", "last_outcome"})

    def _get_state(self) -> dict[str, Any]:
        return {
            "params": self._x.copy(),
            "tasks": self._tasks[: self._n_buf].copy(),
            "returns": self._returns[: self._n_buf].copy(),
            "performance_reached": bool(self._perf_reached),
            "n_iterations": int(self._n_iterations),
            "n_accepted": int(self._n_accepted),
            "n_value_fn_updates": int(self._n_vf),
            "n_monte_carlo_updates": int(self._n_mc),
            "value_source": self._value_source,
            "last_performance": None if math.isnan(self._last_perf) else float(self._last_perf),
            "rejections": self.rejections,
            "last_outcome": self._last_outcome,
        }

    def _set_state(self, state: dict[str, Any]) -> None:
        extra = set(state) - self._STATE_KEYS
        if extra:
            raise ValueError(f"unexpected algorithm state keys {sorted(extra)}")
        d = self.task_space.shape[0]
        x = np.asarray(state["params"], dtype=np.float64)
        if x.shape != (2 * d + d * (d - 1) // 2,) or not np.all(np.isfinite(x)):
            raise ValueError(f"params must hold {2 * d + d * (d - 1) // 2} finite numbers")
        tasks = np.asarray(state["tasks"], dtype=np.float64).reshape(-1, d) if np.size(
            state["tasks"]) else np.empty((0, d))
        returns = np.asarray(state["returns"], dtype=np.float64).reshape(-1)
        if tasks.shape[0] != returns.shape[0] or tasks.shape[0] >= self.update_interval:
            raise ValueError(
                f"tasks and returns must have the same length, below update_interval="
                f"{self.update_interval}")
        if not (np.all(np.isfinite(tasks)) and np.all(np.isfinite(returns))):
            raise ValueError("buffered tasks and returns must be finite")
        source = state["value_source"]
        if source not in ("none", "monte_carlo", "value_fn"):
            raise ValueError(f"value_source must be none, monte_carlo or value_fn; got {source!r}")
        counts = [int(state[k]) for k in ("n_iterations", "n_accepted", "n_value_fn_updates",
                                          "n_monte_carlo_updates")]
        if min(counts) < 0:
            raise ValueError("counters must be >= 0")
        last = state["last_performance"]
        rej = state["rejections"]
        if not isinstance(rej, dict) or set(rej) != set(_REJECTIONS) \
                or any(int(v) != v or v < 0 for v in rej.values()):
            raise ValueError(f"rejections must map each of {list(_REJECTIONS)} to a count >= 0")
        outcome = state["last_outcome"]
        if outcome not in ("none", "accepted", *_REJECTIONS):
            raise ValueError(f"last_outcome must be none, accepted or one of {list(_REJECTIONS)}; "
                             f"got {outcome!r}")
        self._x = x.copy()
        self._tasks = np.empty((self.update_interval, d))
        self._returns = np.empty(self.update_interval)
        self._n_buf = tasks.shape[0]
        self._tasks[: self._n_buf] = tasks
        self._returns[: self._n_buf] = returns
        self._perf_reached = bool(state["performance_reached"])
        self._n_iterations, self._n_accepted, self._n_vf, self._n_mc = counts
        self._value_source = source
        self._last_perf = float("nan") if last is None else float(last)
        self._rejections = {k: int(rej[k]) for k in _REJECTIONS}
        self._last_outcome = outcome


def _slsqp(objective: Callable[[np.ndarray], tuple[float, np.ndarray]], cons: list[dict[str, Any]],
           x0: np.ndarray, bounds: list[tuple[float, float]] | None, std_old: np.ndarray,
           max_kl: float) -> np.ndarray:
    """Minimise ``objective`` under the ``"ineq"`` constraints ``cons`` from ``x0`` with SLSQP,
    in rescaled coordinates ``x = x0 + D y`` (the same problem and minimiser).

    ``D`` holds the old standard deviation of each task dimension for the mean and for the
    off-diagonal entries of ``L`` (of that row), and 1 for the log-diagonal, so that the
    trust region ``KL(p_old || p) <= max_kl`` is about a ball of radius ``sqrt(2 max_kl)`` in
    ``y``; the objective is scaled so that its gradient at ``y = 0`` has that norm. SLSQP's
    first step is the (scaled) negative gradient, and the trust-region constraint has zero
    gradient at ``p_old``, so unscaled (a KL of order 1e5 to a narrow target, or a mean in task
    units with a std of 0.04) it stepped far outside the trust region and failed on most
    updates (issue 17)."""
    d = std_old.shape[0]
    D = np.ones_like(x0)
    D[:d] = std_old
    rows, _ = np.tril_indices(d, -1)
    D[2 * d :] = std_old[rows]
    g0 = objective(x0)[1] * D
    norm = float(np.linalg.norm(g0))
    scale = math.sqrt(2.0 * max_kl) / norm if np.isfinite(norm) and norm > 1e-12 else 1.0

    def fun(y: np.ndarray) -> tuple[float, np.ndarray]:
        f, g = objective(x0 + D * y)
        return f * scale, g * D * scale

    def wrap(c: dict[str, Any]) -> dict[str, Any]:
        return {"type": "ineq", "fun": lambda y: c["fun"](x0 + D * y),
                "jac": lambda y: c["jac"](x0 + D * y) * D}

    ybounds = None
    if bounds is not None:
        ybounds = [((lo - x) / s if np.isfinite(lo) else lo, (hi - x) / s if np.isfinite(hi) else hi)
                   for (lo, hi), x, s in zip(bounds, x0, D)]
    res = minimize(fun, np.zeros_like(x0), jac=True, method="SLSQP", bounds=ybounds,
                   constraints=[wrap(c) for c in cons], options={"maxiter": 100, "ftol": 1e-8})
    return x0 + D * np.asarray(res.x, dtype=np.float64)


def _last_call_cache(fn: Callable[[np.ndarray], Any]) -> Callable[[np.ndarray], Any]:
    """Remember ``fn``'s result for the last ``x`` (SLSQP asks for a constraint's value and
    its Jacobian at the same point in separate calls)."""
    last: list[Any] = [None, None]

    def wrapper(x: np.ndarray) -> Any:
        key = np.asarray(x, dtype=np.float64).tobytes()
        if last[0] != key:
            last[0], last[1] = key, fn(x)
        value, grad = last[1]
        return value, grad.copy()
    return wrapper


def _floor_cov(cov: np.ndarray, space: spaces.Box) -> np.ndarray:
    """A positive-definite covariance: variances at least (1e-3 * range)^2 (a sample set of
    one task has none)."""
    span = np.maximum(space.high - space.low, 1e-12)
    c = 0.5 * (cov + cov.T)
    return c + np.diag(np.maximum((1e-3 * span) ** 2 - np.diag(c), 0.0)) + 1e-12 * np.eye(c.shape[0])
