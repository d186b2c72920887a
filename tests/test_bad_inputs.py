"""Bad input to every public callable of npml (issue 10 §5), in the spirit of scikit-learn's
estimator checks.

Estimators' ``fit``/``predict`` are covered by ``tests/test_common.py``; here are the
functions, the non-estimator classes (constructor and methods) and the estimators' own
public methods (``encode``, ``search``, ``kneighbors``, ``gradient``, ...).  Each case names
every parameter of its callable's signature with a kind and a valid baseline; the generic
generators of ``tests/_battery.py`` then produce NaN/inf, wrong ndim and shape, empty arrays,
strings, misspelt options, out-of-range and huge numbers and overflow-scale data, and each
must give a ``ValueError`` (or ``TypeError``) naming the argument, or finite output where the
input is valid but extreme.  A public callable without a case makes
``test_every_public_callable_has_a_case`` fail.
"""

from __future__ import annotations

import functools
import importlib
import inspect
import warnings

import numpy as np
import pytest
from sklearn.base import BaseEstimator
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process import kernels as K
from sklearn.neural_network import MLPRegressor

from tests._bad_inputs_xfail import XFAIL_BY_BRANCH
from tests._battery import (
    Arr,
    Bools,
    Fixed,
    Int,
    Opt,
    Real,
    Spec,
    Variant,
    assert_finite_output,
    check_variant,
    signature_parameters,
    variants,
)

MODULES = (
    "gaussian_process",
    "kernels",
    "rl",
    "robotics",
    "sim",
    "envs",
    "input_noise",
    "hashing",
    "semi_supervised",
    "datasets",
    "utils",
)

#: Methods of estimators that belong to scikit-learn's API (covered by test_common.py).
SKLEARN_API = {
    "fit",
    "partial_fit",
    "predict",
    "predict_proba",
    "predict_log_proba",
    "decision_function",
    "transform",
    "fit_transform",
    "inverse_transform",
    "fit_predict",
    "score",
    "get_params",
    "set_params",
    "get_metadata_routing",
    "set_output",
    "get_feature_names_out",
}

#: The family each module's source belongs to; failing cases of other branches' families
#: are marked ``xfail(strict=True)`` with the branch that fixes them.
OWNER = {
    "rl": "rl",
    "gaussian_process": "sogp",
    "kernels": "sogp",
    "sim": "sim",
    "envs": "sim",
}

RNG = np.random.default_rng(0)
X2 = RNG.uniform(-1, 1, size=(20, 2))
Y1 = np.sin(2 * X2[:, 0]) + 0.3 * X2[:, 1]
X6 = np.abs(RNG.normal(size=(40, 6)))


# ============================================================================ fitted models
@functools.cache
def _gp():
    return GaussianProcessRegressor(K.RBF(0.7) + K.WhiteKernel(1e-2)).fit(X2, Y1)


@functools.cache
def _sogp():
    from npml.gaussian_process import SparseOnlineGPRegressor

    return SparseOnlineGPRegressor(K.RBF(0.7), capacity=10).fit(X2, Y1)


@functools.cache
def _nigp():
    from npml.input_noise import NIGPRegressor

    return NIGPRegressor(n_iter=1, max_optimizer_iter=20).fit(X2, Y1)


@functools.cache
def _mlp():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return MLPRegressor(
            hidden_layer_sizes=(8,), activation="tanh", max_iter=200, random_state=0
        ).fit(X2, Y1)


@functools.cache
def _wam_data():
    from npml.datasets import make_wam_kinematics

    b = make_wam_kinematics(60, random_state=0)
    return b


@functools.cache
def _codes():
    from npml.hashing import pack_bits

    return pack_bits(RNG.integers(0, 2, size=(30, 16)).astype(bool))


def _index(cls_name: str):
    import npml.hashing as h

    idx = getattr(h, cls_name)(16)
    idx.add(_codes())
    return idx


@functools.cache
def _encoder(name: str):
    import npml.hashing as h

    kw = {"n_bits": 4}
    if name in ("RandomHyperplaneLSH", "KernelLSH", "ITQ"):
        kw["random_state"] = 0
    if name == "KernelLSH":
        kw.update(n_samples=15)
    return getattr(h, name)(**kw).fit(X6)


@functools.cache
def _hnn():
    from npml.hashing import HashingNearestNeighbors, RandomHyperplaneLSH

    return HashingNearestNeighbors(RandomHyperplaneLSH(16, random_state=0), n_neighbors=3).fit(X2)


@functools.cache
def _ik_models():
    from npml.robotics import (
        ForwardModelIK,
        JointKernelSupportIK,
        StructuredOutputGPIK,
    )

    b = _wam_data()
    X, Q = b.target[:40], b.data[:40]
    return {
        "ForwardModelIK": ForwardModelIK(max_search_iter=20).fit(X, Q),
        "JointKernelSupportIK": JointKernelSupportIK(max_search_iter=20).fit(X, Q),
        "StructuredOutputGPIK": StructuredOutputGPIK(max_search_iter=20).fit(X, Q),
    }


@functools.cache
def _alignment():
    from npml.robotics import LinearTaskAlignment

    S = RNG.normal(size=(30, 3))
    return LinearTaskAlignment(2).fit(S, S @ RNG.normal(size=(3, 3)))


@functools.cache
def _kin():
    from npml.sim import KinematicModel, wam_spec

    return KinematicModel(wam_spec().compile())


def _sim(ball=None):
    from npml.sim import make_simulation

    return make_simulation(ball=ball)


HOME = np.array([0.0, 0.25, 0.0, 2.25, 0.0, -0.8, 0.0])


def _lqr():
    from npml.rl import LinearQuadraticTask

    return LinearQuadraticTask()


GAIN = np.array([[-0.5, -0.5]])


@functools.cache
def _rollouts():
    S, A, R = _lqr().rollouts(GAIN, n_episodes=4, horizon=5, action_std=0.3, random_state=0)[:3]
    return S, A, R


@functools.cache
def _transitions():
    from npml.rl import Transitions

    S, A, R, S_next = _lqr().rollouts(GAIN, n_episodes=4, horizon=5, action_std=0.3, random_state=0)
    episode = np.repeat(np.arange(4), 5)
    truncated = np.tile(np.arange(5) == 4, 4)
    return Transitions(S, A, R, S_next, np.zeros(20, bool), truncated, episode)


def _lq_env():
    import gymnasium as gym

    import npml.envs  # noqa: F401

    return gym.make("npml/LinearQuadratic-v0", max_episode_steps=10)


def _pg_learner():
    from npml.rl import LinearGaussianPolicy, PolicyGradientLearner

    policy = LinearGaussianPolicy(GAIN, 0.3)
    return PolicyGradientLearner(_lq_env(), policy, episodes_per_iter=2, random_state=0)


@functools.cache
def _klstd(cls_name: str = "KernelLSTD"):
    import npml.rl as rl

    S, _, R = _rollouts()
    return getattr(rl, cls_name)(K.RBF(1.0), max_basis=10).fit(S[:-1], R[:-1], S[1:])


@functools.cache
def _ospg():
    from npml.rl import OnlineShortestPathGraph

    tr = _transitions()
    # epsilon wide enough for one connected graph (finite path lengths everywhere)
    return OnlineShortestPathGraph(5.0, node_spacing=0.1, length_scale=0.5).fit(
        tr.states, tr.episode
    )


@functools.cache
def _control(cls_name: str):
    import npml.rl as rl

    feats = rl.RBFFeatures(np.array([[0.0, 0.0], [1.0, 1.0], [-1.0, 0.5]]), 0.7)
    return getattr(rl, cls_name)(feats, np.array([[-1.0], [0.0], [1.0]])).fit(_transitions())


def _step(env, action):
    env.reset(seed=0)
    obs, reward, *_ = env.step(action)
    return obs, float(reward)


# ============================================================================ the table
def _specs() -> list[Spec]:
    import npml.datasets as ds
    import npml.envs as envs
    import npml.gaussian_process as gp
    import npml.hashing as h
    import npml.input_noise as inn
    import npml.kernels as kn
    import npml.rl as rl
    import npml.robotics as rb
    import npml.semi_supervised as ss
    import npml.sim as sim
    import npml.utils as ut

    S, A, R = _rollouts()
    n = S.shape[0]
    b = _wam_data()
    Xw, Qw = b.target[:10], b.data[:10]  # positions (n, 3), postures (n, 4)
    kern = Fixed(K.RBF(0.7), "a kernel object")
    specs: list[Spec] = []
    add = specs.append

    # ------------------------------------------------------------------ gaussian_process
    add(
        Spec("gaussian_process.check_supported_kernel", gp.check_supported_kernel, {"kernel": kern})
    )
    add(
        Spec(
            "gaussian_process.kernel_derivatives",
            gp.kernel_derivatives,
            {
                "kernel": kern,
                "X": Arr(X2[:5], fixed_axes=(1,)),
                "Y": Arr(X2[:4], fixed_axes=(1,)),
                "order": Int(2, low=0, high=2),
            },
        )
    )
    add(Spec("gaussian_process.kernel_expansion", gp.kernel_expansion, {"model": Fixed(_gp())}))
    for fn in ("predict_gradient", "predict_hessian"):
        add(
            Spec(
                f"gaussian_process.{fn}",
                getattr(gp, fn),
                {"model": Fixed(_gp(), "a fitted model"), "X": Arr(X2[:5], fixed_axes=(1,))},
            )
        )

    # ------------------------------------------------------------------ kernels
    # The kernel layer (npml.kernels) and its re-exports in npml.gaussian_process.
    add(Spec("kernels.check_supported_kernel", kn.check_supported_kernel, {"kernel": kern}))
    add(
        Spec(
            "kernels.kernel_derivatives",
            kn.kernel_derivatives,
            {
                "kernel": kern,
                "X": Arr(X2[:5], fixed_axes=(1,)),
                "Y": Arr(X2[:4], fixed_axes=(1,)),
                "order": Int(2, low=0, high=2),
            },
        )
    )
    add(Spec("kernels.kernel_expansion", kn.kernel_expansion, {"model": Fixed(_gp())}))
    expansion_args = {
        "kernel": kern,
        "centres": Arr(X2[:5], rows=True),
        "weights": Arr(np.linspace(-0.5, 0.5, 5)[:, None], rows=True),
        "y_scale": Arr(np.array([2.0]), fixed_axes=(0,)),
        "y_offset": Arr(np.array([0.5]), fixed_axes=(0,)),
        "squeeze": Fixed(True, "a flag (squeeze=True with two targets is refused)"),
    }
    for mod in ("kernels", "gaussian_process"):
        add(
            Spec(
                f"{mod}.KernelExpansion",
                kn.KernelExpansion,
                expansion_args,
                # the record is built and evaluated: its mean must be finite
                call=lambda **kw: kn.KernelExpansion(**kw).mean(X2[:3]),
            )
        )
    add(
        Spec(
            "kernels.KernelExpansion.mean",
            kn.KernelExpansion.mean,
            {"X": Arr(X2[:3], fixed_axes=(1,))},
            call=lambda X: kn.kernel_expansion(_gp()).mean(X),
        )
    )
    add(Spec("kernels.has_kernel_expansion", kn.has_kernel_expansion, {"model": Fixed(_gp())}))
    add(Spec("kernels.describe_kernel", kn.describe_kernel, {"kernel": kern}))
    add(
        Spec(
            "kernels.KernelDescription",
            kn.KernelDescription,
            {
                "kind": Opt("rbf", tuple(kn.RADIAL_CODES)),
                "kernel": kern,
                "amplitude": Real(1.5),
                "length_scale": Arr(np.array([0.7, 0.4]), data=False),
                "extra": Real(0.0),
                "parts": Fixed((), "operands (a tuple of descriptions; a wrong count is refused)"),
                "reason": Fixed("", "free text"),
            },
            # the description is built and compiled into a closure: its values must be finite
            call=lambda **kw: kn.make_kernel_vector(kn.KernelDescription(**kw))(X2[0], X2),
        )
    )
    add(
        Spec(
            "kernels.KernelDescription.first_unsupported",
            kn.KernelDescription.first_unsupported,
            {},
            call=lambda: (
                kn.describe_kernel(K.RBF(0.7) * K.ExpSineSquared()).first_unsupported().kind
            ),
        )
    )
    add(
        Spec(
            "kernels.KernelDescription.scaled",
            kn.KernelDescription.scaled,
            {"factor": Real(2.0)},
            call=lambda factor: kn.describe_kernel(K.RBF(0.7)).scaled(factor).amplitude,
        )
    )
    add(
        Spec(
            "kernels.CompiledSpec",
            kn.CompiledSpec,
            {
                "code": Int(4, low=0, high=4),
                "amplitude": Real(1.5),
                "inv_l2": Arr(np.array([2.0, 6.0])),
                "extra": Real(1.0, 0.0, include_low=False),
            },
            call=lambda **kw: kn.CompiledSpec(**kw).inv_l2,
        )
    )
    add(
        Spec(
            "kernels.compiled_spec",
            kn.compiled_spec,
            {"kernel": kern, "n_features": Int(2, low=1)},
            call=lambda **kw: kn.compiled_spec(**kw).inv_l2,
        )
    )
    add(
        Spec(
            "kernels.make_kernel_vector",
            kn.make_kernel_vector,
            {"kernel": kern},
            call=lambda kernel: kn.make_kernel_vector(kernel)(X2[0], X2),
        )
    )
    add(
        Spec(
            "kernels.make_kernel_diag",
            kn.make_kernel_diag,
            {"kernel": kern, "n_features": Int(2, low=1)},
            call=lambda kernel, n_features: kn.make_kernel_diag(kernel, n_features)(X2[0]),
        )
    )
    add(
        Spec(
            "kernels.median_pairwise_distance",
            kn.median_pairwise_distance,
            {"X": Arr(X2)},
        )
    )
    add(
        Spec(
            "kernels.radial_profile",
            kn.radial_profile,
            {
                "code": Int(4, low=0, high=4),
                # an empty r2 gives empty profiles, as numpy's elementwise functions do; +inf
                # is a valid squared distance (profile 0), so NaN, -inf and negatives are
                # checked in tests/kernels instead of by the generic nan/inf variants
                "r2": Arr(np.array([0.0, 0.5, 2.0]), ndim=(0, 1, 2), empty=False, nan=False),
                "extra": Real(1.0, 0.0, include_low=False),
                "order": Int(2, low=0, high=2),
            },
        )
    )
    add(
        Spec(
            "gaussian_process.SparseOnlineGPRegressor.kernel_expansion",
            gp.SparseOnlineGPRegressor.kernel_expansion,
            {},
            call=lambda: _sogp().kernel_expansion().mean(X2[:3]),
        )
    )
    add(
        Spec(
            "input_noise.NIGPRegressor.kernel_expansion",
            inn.NIGPRegressor.kernel_expansion,
            {},
            call=lambda: _nigp().kernel_expansion().mean(X2[:3]),
        )
    )

    # ------------------------------------------------------------------ rl
    # (the rl API of the merged rl branch: Transitions-based learners, gymnasium roll-outs)
    tr = _transitions()
    Sr, Ar, Rr = tr.states, tr.actions, tr.rewards
    lgp = rl.LinearGaussianPolicy(GAIN, 0.3)
    add(
        Spec(
            "rl.returns_to_go",
            rl.returns_to_go,
            {"R": Arr(R), "episode_length": Int(5, low=1), "discount": Real(0.9, 0.0, 1.0)},
        )
    )
    tr_args = {
        "states": Arr(Sr, fixed_axes=(1,), rows=True),
        "actions": Arr(Ar, ndim=(1, 2)),
        "rewards": Arr(Rr),
        "next_states": Arr(tr.next_states, fixed_axes=(1,)),
        "terminated": Bools(tr.terminated),
        "truncated": Bools(tr.truncated),
        "episode": Arr(tr.episode, data=False, nan=False),
    }
    add(
        Spec(
            "rl.Transitions",
            rl.Transitions,
            tr_args,
            call=lambda **kw: rl.Transitions(**kw).returns_to_go(0.9),
        )
    )
    add(
        Spec(
            "rl.Transitions.episode_index",
            rl.Transitions.episode_index,
            {},
            call=lambda: _transitions().episode_index(),
        )
    )
    add(
        Spec(
            "rl.Transitions.select_episodes",
            rl.Transitions.select_episodes,
            {"which": Arr(np.array([0, 2]), data=False, nan=False, empty=False)},
            call=lambda which: _transitions().select_episodes(which).rewards,
        )
    )
    for meth in ("returns_to_go", "step_discounts", "episode_returns"):
        add(
            Spec(
                f"rl.Transitions.{meth}",
                getattr(rl.Transitions, meth),
                {"discount": Real(0.9, 0.0, 1.0)},
                call=lambda meth=meth, **kw: getattr(_transitions(), meth)(**kw),
            )
        )
    add(
        Spec(
            "rl.collect_rollouts",
            rl.collect_rollouts,
            {
                "env": Fixed(None, "a gymnasium environment"),
                "policy": Fixed(lgp, "a policy object"),
                "n_episodes": Int(2, low=1),
                "n_steps": Fixed(None, "None or an int (one of n_episodes / n_steps)"),
                "random_state": Fixed(0, "a seed"),
                "reset_options": Fixed(None, "a dict"),
                "on_reset": Fixed(None, "a callable"),
            },
            call=lambda env, **kw: rl.collect_rollouts(_lq_env(), **kw).rewards,
        )
    )
    add(
        Spec(
            "rl.proximity_graph",
            rl.proximity_graph,
            {
                "X": Arr(Sr[:8], fixed_axes=(), rows=False),
                "kind": Opt("knn", ("knn", "esig")),
                "n_neighbors": Int(3, low=1),
            },
        )
    )
    # ---- policies
    feats = rl.RBFFeatures(np.array([[0.0, 0.0], [1.0, 1.0], [-1.0, 0.5]]), 0.7)
    add(
        Spec(
            "rl.RBFFeatures",
            rl.RBFFeatures,
            {
                "centers": Arr(np.array([[0.0, 0.0], [1.0, 1.0], [-1.0, 0.5]]), fixed_axes=(1,)),
                "widths": Arr(np.array([0.7, 0.5]), ndim=(0, 1, 2)),
                "bias": Fixed(True, "a flag"),
                "normalize": Fixed(False, "a flag"),
            },
            call=lambda **kw: rl.RBFFeatures(**kw).transform(Sr[:4]),
        )
    )
    for meth in ("transform", "__call__"):
        add(
            Spec(
                f"rl.RBFFeatures.{meth}",
                getattr(rl.RBFFeatures, meth),
                {"S": Arr(Sr[:4], fixed_axes=(1,))},
                call=lambda meth=meth, **kw: getattr(feats, meth)(**kw),
            )
        )
    add(
        Spec(
            "rl.LinearGaussianPolicy",
            rl.LinearGaussianPolicy,
            {
                # one action's gain may be a flat (n_states,) row
                "gain": Arr(GAIN, ndim=(1, 2), fixed_axes=()),
                "std": Real(0.3, 0.0, include_low=False),
                "features": Fixed(None, "None or a feature map"),
            },
            call=lambda **kw: rl.LinearGaussianPolicy(**kw).log_prob_gradient(Sr, Ar),
        )
    )
    s_arg = {"S": Arr(Sr[:4], fixed_axes=(1,))}
    for meth in ("phi", "mean", "mean_jacobian"):
        add(
            Spec(
                f"rl.LinearGaussianPolicy.{meth}",
                getattr(rl.LinearGaussianPolicy, meth),
                s_arg,
                call=lambda meth=meth, **kw: getattr(lgp, meth)(**kw),
            )
        )
    std_arg = {"std": Fixed(None, "None or per-state stds (checked as an array below)")}
    sa_args = {
        "S": Arr(Sr, fixed_axes=(1,), rows=True),
        "A": Arr(Ar, ndim=(1, 2), fixed_axes=(1,)),
    } | std_arg
    add(
        Spec(
            "rl.LinearGaussianPolicy.log_prob_gradient",
            rl.LinearGaussianPolicy.log_prob_gradient,
            sa_args,
            call=lambda **kw: lgp.log_prob_gradient(**kw),
        )
    )
    rbfp = rl.RBFNetworkPolicy(np.array([[0.0, 0.0], [1.0, 1.0]]), 0.8, std=0.3)
    add(
        Spec(
            "rl.RBFNetworkPolicy",
            rl.RBFNetworkPolicy,
            {
                "centers": Arr(np.array([[0.0, 0.0], [1.0, 1.0]]), fixed_axes=(1,)),
                "widths": Real(0.8, 0.0, include_low=False),
                "n_actions": Int(1, low=1),
                "weights": Fixed(None, "None or an array (shape set by centers/n_actions)"),
                "std": Real(0.3, 0.0, include_low=False),
                "learn_centers": Fixed(True, "a flag"),
                "learn_widths": Fixed(True, "a flag"),
            },
            call=lambda **kw: rl.RBFNetworkPolicy(**kw).log_prob_gradient(Sr, Ar),
        )
    )
    for meth in ("mean", "mean_jacobian"):
        add(
            Spec(
                f"rl.RBFNetworkPolicy.{meth}",
                getattr(rl.RBFNetworkPolicy, meth),
                s_arg,
                call=lambda meth=meth, **kw: getattr(rbfp, meth)(**kw),
            )
        )
    for owner, pol in (("LinearGaussianPolicy", lgp), ("RBFNetworkPolicy", rbfp)):
        cls = getattr(rl, owner)
        add(
            Spec(
                f"rl.{owner}.sample",
                cls.sample,
                s_arg | {"random_state": Fixed(0, "a seed")} | std_arg,
                call=lambda pol=pol, **kw: pol.sample(**kw),
            )
        )
        add(
            Spec(
                f"rl.{owner}.log_prob",
                cls.log_prob,
                sa_args,
                call=lambda pol=pol, **kw: pol.log_prob(**kw),
            )
        )
        if owner == "RBFNetworkPolicy":
            add(
                Spec(
                    f"rl.{owner}.log_prob_gradient",
                    cls.log_prob_gradient,
                    sa_args,
                    call=lambda pol=pol, **kw: pol.log_prob_gradient(**kw),
                )
            )
        add(Spec(f"rl.{owner}.copy", cls.copy, {}, call=lambda pol=pol: pol.copy().theta))
        add(
            Spec(
                f"rl.{owner}.with_theta",
                cls.with_theta,
                {"theta": Arr(pol.theta.copy(), fixed_axes=(0,))},
                call=lambda pol=pol, **kw: pol.with_theta(**kw).mean(Sr[:3]),
            )
        )
    smp = rl.SoftmaxPolicy(3, 2, temperature=1.0)
    ad = np.array([0, 1, 2, 1])
    add(
        Spec(
            "rl.SoftmaxPolicy",
            rl.SoftmaxPolicy,
            {
                "n_actions": Int(3, low=1),
                "n_features": Int(2, low=1),
                "features": Fixed(None, "None or a feature map"),
                "weights": Fixed(None, "None or an array (shape set by n_actions/n_features)"),
                "temperature": Real(1.0, 0.0, include_low=False),
            },
            call=lambda **kw: rl.SoftmaxPolicy(**kw).probabilities(Sr[:4]),
        )
    )
    for meth in ("phi", "probabilities", "mean"):
        add(
            Spec(
                f"rl.SoftmaxPolicy.{meth}",
                getattr(rl.SoftmaxPolicy, meth),
                s_arg,
                call=lambda meth=meth, **kw: getattr(smp, meth)(**kw),
            )
        )
    add(
        Spec(
            "rl.SoftmaxPolicy.sample",
            rl.SoftmaxPolicy.sample,
            s_arg | {"random_state": Fixed(0, "a seed")},
            call=lambda **kw: smp.sample(**kw),
        )
    )
    for meth in ("log_prob", "log_prob_gradient"):
        add(
            Spec(
                f"rl.SoftmaxPolicy.{meth}",
                getattr(rl.SoftmaxPolicy, meth),
                {
                    "S": Arr(Sr[:4], fixed_axes=(1,), rows=True),
                    # action indices: NaN / overflow do not apply, an index is refused below
                    "A": Arr(ad, data=False, nan=False, numeric=False),
                },
                call=lambda meth=meth, **kw: getattr(smp, meth)(**kw),
            )
        )
    add(Spec("rl.SoftmaxPolicy.copy", rl.SoftmaxPolicy.copy, {}, call=lambda: smp.copy().theta))
    add(
        Spec(
            "rl.SoftmaxPolicy.with_theta",
            rl.SoftmaxPolicy.with_theta,
            {"theta": Arr(smp.theta.copy(), fixed_axes=(0,))},
            call=lambda **kw: smp.with_theta(**kw).probabilities(Sr[:3]),
        )
    )
    # ---- policy gradient
    pg_args = {
        "estimator": Opt("mc", ("gp", "mc", "all-action", "bq", "bq2", "oracle")),
        "regressor": Fixed(None),
        "discount": Real(0.9, 0.0, 1.0, include_high=False),
        "state_discount": Fixed(True, "a flag"),
        "baseline": Opt("mean", ("mean", "gp", "crossfit")),
        "n_folds": Int(2, low=2),
        "reuse": Fixed(False, "a flag"),
        "capacity": Int(50, low=1),
        "action_length_scale_bounds": Fixed((0.3, 10.0), "a (low, high) pair"),
        "bq_noise": Real(0.1, 0.0, include_low=False),
        "q_function": Fixed(None, "None or a callable"),
        "hyperparameters": Opt("first", ("first", "every")),
        "random_state": Fixed(0, "a seed"),
    }
    add(
        Spec(
            "rl.GPPolicyGradient",
            rl.GPPolicyGradient,
            pg_args,
            call=lambda **kw: rl.GPPolicyGradient(**kw).gradient(lgp, S, A, R, 5),
        )
    )
    grad_args = {
        "policy": Fixed(lgp, "a policy object"),
        "data": Arr(S, fixed_axes=(1,), rows=True),
        "A": Arr(A, ndim=(1, 2), fixed_axes=(1,)),  # one action: (n,) or (n, 1)
        "R": Arr(R),
        "episode_length": Int(5, low=1),
        "std": Fixed(None, "None or per-state stds"),
    }
    for est in ("mc", "gp"):
        add(
            Spec(
                f"rl.GPPolicyGradient.gradient[{est}]",
                rl.GPPolicyGradient.gradient,
                grad_args,
                call=lambda est=est, **kw: rl.GPPolicyGradient(est, capacity=50).gradient(**kw),
            )
        )

    def _fitted_pg():
        est = rl.GPPolicyGradient("gp", capacity=50)
        est.gradient(lgp, S, A, R, 5)
        return est

    add(
        Spec(
            "rl.GPPolicyGradient.exploration_std",
            rl.GPPolicyGradient.exploration_std,
            {
                "S": Arr(S[:5], fixed_axes=(1,)),
                "A": Fixed(None, "ignored (the std depends on the state only)"),
                "scale": Real(1.0, 0.0, include_low=False),
                "policy": Fixed(None, "None or a policy object"),
            },
            call=lambda **kw: _fitted_pg().exploration_std(**kw),
        )
    )
    add(
        Spec(
            "rl.GPPolicyGradient.q_function_",
            rl.GPPolicyGradient.q_function_,
            {"policy": Fixed(lgp, "a policy object")},
            call=lambda policy: _fitted_pg().q_function_(policy)(S[:3], A[:3]),
        )
    )
    add(
        Spec(
            "rl.GPPolicyGradient.default_regressor",
            rl.GPPolicyGradient.default_regressor,
            {"n_states": Int(2, low=1), "n_actions": Int(1, low=1)},
            call=lambda **kw: rl.GPPolicyGradient().default_regressor(**kw).capacity,
        )
    )
    add(
        Spec(
            "rl.ParamsMixin.get_params",
            rl.GPPolicyGradient.get_params,
            {"deep": Fixed(True, "a flag")},
            call=lambda **kw: len(rl.GPPolicyGradient().get_params(**kw)),
        )
    )
    add(
        Spec(
            "rl.ParamsMixin.set_params",
            rl.GPPolicyGradient.set_params,
            # the values are checked by each class's own case (validated when used)
            {"**params": Fixed({"discount": 0.5}, "parameter values")},
            call=lambda **kw: rl.GPPolicyGradient().set_params(**kw["**params"]).discount,
        )
    )

    def q_model(S, A):
        return -np.sum(np.asarray(S) ** 2, axis=-1) - np.sum(np.asarray(A) ** 2, axis=-1)

    gibbs = {
        "q_model": Fixed(q_model, "a callable"),
        "controller": Fixed(lgp, "a policy object"),
        "beta": Real(1.0, 0.0),  # beta = 0 is valid: uniform over the candidates
        "sigma_e": Real(0.3, 0.0, include_low=False),
        "n_candidates": Int(11, low=2, huge=10**6),
        "width": Real(3.0, 0.0, include_low=False),
        "normalize": Fixed(False, "a flag"),
    }
    add(
        Spec(
            "rl.GibbsExplorationPolicy",
            rl.GibbsExplorationPolicy,
            gibbs,
            call=lambda **kw: rl.GibbsExplorationPolicy(**kw).sample(S[:3], random_state=0),
        )
    )
    for meth in ("candidates", "sample"):
        add(
            Spec(
                f"rl.GibbsExplorationPolicy.{meth}",
                getattr(rl.GibbsExplorationPolicy, meth),
                {"S": Arr(S[:3], fixed_axes=(1,))}
                | ({"random_state": Fixed(0, "a seed")} if meth == "sample" else {}),
                call=lambda meth=meth, **kw: getattr(
                    rl.GibbsExplorationPolicy(q_model, lgp, n_candidates=11), meth
                )(**kw),
            )
        )
    # ---- learner
    add(
        Spec(
            "rl.PolicyGradientLearner",
            rl.PolicyGradientLearner,
            {
                "env": Fixed(None, "a gymnasium environment"),
                "policy": Fixed(lgp, "a policy object"),
                "estimator": Fixed(None, "None or a gradient estimator"),
                "exploration": Opt("fixed", ("fixed", "gp-variance", "gibbs")),
                "exploration_scale": Real(1.0, 0.0, include_low=False),
                "min_std": Real(0.05, 0.0, include_low=False),
                "max_std": Real(2.0, 0.0, include_low=False),
                "gibbs_beta": Real(5.0, 0.0),
                "episodes_per_iter": Int(2, low=1),
                "learning_rate": Real(0.05, 0.0, include_low=False),
                "reset_hook": Fixed(None, "None or a callable"),
                "random_state": Fixed(0, "a seed"),
            },
            call=lambda env, **kw: (
                rl.PolicyGradientLearner(_lq_env(), **kw).learn(60).policy_.theta
            ),
        )
    )
    add(
        Spec(
            "rl.PolicyGradientLearner.learn",
            rl.PolicyGradientLearner.learn,
            {"total_steps": Int(60, low=1)},
            call=lambda **kw: _pg_learner().learn(**kw).policy_.theta,
        )
    )
    add(
        Spec(
            "rl.PolicyGradientLearner.evaluate",
            rl.PolicyGradientLearner.evaluate,
            {
                "n_episodes": Int(2, low=1),
                "random_state": Fixed(0, "a seed"),
                "deterministic": Fixed(True, "a flag"),
            },
            call=lambda **kw: _pg_learner().learn(20).evaluate(**kw),
        )
    )
    # ---- value learning
    for cls_name in ("KernelLSTD", "KernelRLSTD"):
        cls = getattr(rl, cls_name)
        klstd_args = {
            "kernel": kern,
            "discount": Real(0.9, 0.0, 1.0, include_high=False),
            "ald_threshold": Real(0.01, 0.0),
            "max_basis": Int(10, low=1, huge=10**6),
            "basis": Fixed(None, "None or an array of basis states"),
            "regularization": Real(1e-3, 0.0, include_low=False),
            "admission": Opt("ald", ("ald", "laplacian")),
            "replacement": Fixed(None, "None or 'laplacian'"),
            "graph": Opt("knn", ("knn", "esig")),
            "graph_neighbors": Int(5, low=1),
            "admission_quantile": Real(0.25, 0.0, 1.0),
        }
        add(
            Spec(
                f"rl.{cls_name}",
                cls,
                klstd_args,
                call=lambda cls=cls, **kw: cls(**kw).fit(S[:-1], R[:-1], S[1:]).predict(S[:3]),
            )
        )
        trans = {
            "S": Arr(S[:-1], fixed_axes=(1,), rows=True),
            "R": Arr(R[:-1]),
            "S_next": Arr(S[1:], fixed_axes=(1,)),
            "terminal": Bools(np.zeros(n - 1, bool)),
        }
        for meth in ("fit", "partial_fit"):
            add(
                Spec(
                    f"rl.{cls_name}.{meth}",
                    getattr(cls, meth),
                    trans,
                    call=lambda cls=cls, meth=meth, **kw: getattr(
                        cls(K.RBF(1.0), max_basis=10), meth
                    )(**kw).predict(S[:3]),
                )
            )
        add(
            Spec(
                f"rl.{cls_name}.predict",
                cls.predict,
                {"S": Arr(S[:3], fixed_axes=(1,))},
                call=lambda cls_name=cls_name, **kw: _klstd(cls_name).predict(**kw),
            )
        )
    add(
        Spec(
            "rl.batch_lstd",
            rl.batch_lstd,
            {
                "kernel": kern,
                "basis": Arr(S[:4], fixed_axes=(1,)),
                "S": Arr(S[:-1], fixed_axes=(1,), rows=True),
                "R": Arr(R[:-1]),
                "S_next": Arr(S[1:], fixed_axes=(1,)),
                "discount": Real(0.9, 0.0, 1.0),
                "terminal": Bools(np.zeros(n - 1, bool)),
                "regularization": Real(1e-6, 0.0),
            },
        )
    )
    # ---- manifold kernels and control on them
    add(
        Spec(
            "rl.OnlineShortestPathGraph",
            rl.OnlineShortestPathGraph,
            {
                "epsilon": Real(0.8, 0.0, include_low=False),
                "node_spacing": Real(0.1, 0.0),
                "length_scale": Real(0.5, 0.0, include_low=False),
                "edge_weight": Opt("distance", ("distance", "squared")),
                "temporal_edges": Fixed(True, "a flag"),
                "rule": Opt("nearest", ("nearest", "kernel")),
                "max_nodes": Int(200, low=1, huge=10**9),
                "normalize": Fixed(False, "a flag"),
            },
            call=lambda **kw: rl.OnlineShortestPathGraph(**kw).fit(Sr).transform(Sr[:3]),
        )
    )
    ep_args = {
        # a fresh graph takes states of any dimension
        "S": Arr(Sr, rows=True),
        "episode": Arr(tr.episode, data=False, nan=False),
    }
    for meth in ("fit", "partial_fit"):
        add(
            Spec(
                f"rl.OnlineShortestPathGraph.{meth}",
                getattr(rl.OnlineShortestPathGraph, meth),
                ep_args,
                call=lambda meth=meth, **kw: getattr(
                    rl.OnlineShortestPathGraph(0.8, node_spacing=0.1, length_scale=0.5), meth
                )(**kw).transform(Sr[:3]),
            )
        )
    for meth in ("path_lengths", "transform"):
        add(
            Spec(
                f"rl.OnlineShortestPathGraph.{meth}",
                getattr(rl.OnlineShortestPathGraph, meth),
                {"X": Arr(Sr[:3], fixed_axes=(1,))},
                call=lambda meth=meth, **kw: getattr(_ospg(), meth)(**kw),
            )
        )
    acts = np.array([[-1.0], [0.0], [1.0]])
    for cls_name in ("KernelBasedQIteration", "LeastSquaresPolicyIteration"):
        cls = getattr(rl, cls_name)
        args = {
            "features": Fixed(feats, "a feature map"),
            "actions": Arr(acts, ndim=(1, 2), fixed_axes=(1,)),
            "discount": Real(0.9, 0.0, 1.0, include_high=False),
            "n_iter": Int(20, low=1),
            "prior_value": Real(0.0),
        }
        if cls_name == "KernelBasedQIteration":
            args |= {"tol": Real(1e-6, 0.0)}
        else:
            args |= {"regularization": Real(1e-3, 0.0, include_low=False)}
        add(
            Spec(
                f"rl.{cls_name}",
                cls,
                args,
                call=lambda cls=cls, **kw: cls(**kw).fit(_transitions()).q_values(Sr[:3]),
            )
        )
        add(
            Spec(
                f"rl.{cls_name}.fit",
                cls.fit,
                {"data": Fixed(tr, "a Transitions (checked by its own case)")},
                call=lambda cls=cls, **kw: cls(feats, acts).fit(**kw).q_values(Sr[:3]),
            )
        )
        meths = ["q_values", "predict", "sample"] + (
            ["value"] if cls_name == "KernelBasedQIteration" else []
        )
        for meth in meths:
            add(
                Spec(
                    f"rl.{cls_name}.{meth}",
                    getattr(cls, meth),
                    s_arg | ({"random_state": Fixed(0, "a seed")} if meth == "sample" else {}),
                    call=lambda cls_name=cls_name, meth=meth, **kw: getattr(
                        _control(cls_name), meth
                    )(**kw),
                )
            )
    # ---- the closed-form oracle
    lqr_args = {
        "A": Arr(np.eye(2), fixed_axes=(0, 1)),
        "B": Arr(np.ones((2, 1)), fixed_axes=(0,)),
        "Q": Arr(np.eye(2), fixed_axes=(0, 1)),
        "R": Arr(np.eye(1)),
        "noise_std": Real(0.01, 0.0),
        "discount": Real(0.9, 0.0, 1.0, include_high=False),
        "reward_noise_std": Real(0.0, 0.0),
    }
    add(
        Spec(
            "rl.LinearQuadraticTask",
            rl.LinearQuadraticTask,
            lqr_args,
            call=lambda **kw: rl.LinearQuadraticTask(**kw).expected_return(GAIN, horizon=5),
        )
    )
    gain_arr = Arr(GAIN, ndim=(1, 2), fixed_axes=(0, 1), data=False)  # one action: flat K ok
    horizon_args = {
        "K": gain_arr,
        "horizon": Int(5, low=1),
        "action_std": Real(0.3, 0.0),
        "start_std": Real(1.0, 0.0),
    }
    lq = rl.LinearQuadraticTask
    add(
        Spec(
            "rl.LinearQuadraticTask.value_matrix",
            lq.value_matrix,
            {"K": gain_arr, "action_std": Real(0.3, 0.0)},
            call=lambda **kw: _lqr().value_matrix(**kw),
        )
    )
    add(
        Spec(
            "rl.LinearQuadraticTask.finite_horizon_values",
            lq.finite_horizon_values,
            {"K": gain_arr, "horizon": Int(5, low=1), "action_std": Real(0.3, 0.0)},
            call=lambda **kw: _lqr().finite_horizon_values(**kw),
        )
    )
    add(
        Spec(
            "rl.LinearQuadraticTask.action_value",
            lq.action_value,
            {
                "S": Arr(S[:4], fixed_axes=(1,), rows=True),
                "A": Arr(A[:4], fixed_axes=(1,)),
                "steps": Arr(np.array([0, 1, 2, 3]), data=False, nan=False),
                "K": gain_arr,
                "horizon": Int(5, low=1),
                "action_std": Real(0.3, 0.0),
            },
            call=lambda **kw: _lqr().action_value(**kw),
        )
    )
    add(
        Spec(
            "rl.LinearQuadraticTask.expected_return",
            lq.expected_return,
            horizon_args,
            call=lambda **kw: _lqr().expected_return(**kw),
        )
    )
    add(
        Spec(
            "rl.LinearQuadraticTask.expected_return_gradient",
            lq.expected_return_gradient,
            horizon_args | {"eps": Real(1e-5, 0.0, include_low=False)},
            call=lambda **kw: _lqr().expected_return_gradient(**kw),
        )
    )
    add(
        Spec(
            "rl.LinearQuadraticTask.optimal_gain",
            lq.optimal_gain,
            {},
            call=lambda: _lqr().optimal_gain(),
        )
    )
    add(
        Spec(
            "rl.LinearQuadraticTask.value",
            lq.value,
            {"S": Arr(S[:4], fixed_axes=(1,)), "K": gain_arr, "action_std": Real(0.3, 0.0)},
            call=lambda **kw: _lqr().value(**kw),
        )
    )
    add(
        Spec(
            "rl.LinearQuadraticTask.rollouts",
            lq.rollouts,
            {
                "K": gain_arr,
                "n_episodes": Int(2, low=1),
                "horizon": Int(3, low=1),
                "action_std": Real(0.3, 0.0),
                "start_std": Real(1.0, 0.0),
                "random_state": Fixed(0, "a seed"),
            },
            call=lambda **kw: _lqr().rollouts(**kw),
        )
    )

    # ------------------------------------------------------------------ robotics
    wam = rb.BarrettWAM()
    add(
        Spec(
            "robotics.BarrettWAM",
            rb.BarrettWAM,
            {"active_joints": Int(4, low=1, high=7)},
            call=lambda active_joints: rb.BarrettWAM(active_joints).forward_kinematics(
                np.zeros(active_joints)
            ),
        )
    )
    add(
        Spec(
            "robotics.DHArm",
            rb.DHArm,
            {
                "dh": Arr(rb.BarrettWAM.DH, fixed_axes=(1,)),
                "joint_limits": Arr(rb.BarrettWAM.JOINT_LIMITS, fixed_axes=(0, 1), data=False),
                "active_joints": Int(7, low=1, high=7),
            },
            call=lambda **kw: rb.DHArm(**kw).forward_kinematics(HOME),
        )
    )
    for meth in ("link_transforms", "forward_kinematics", "jacobian"):
        add(
            Spec(
                f"robotics.DHArm.{meth}",
                getattr(rb.DHArm, meth),
                {"q": Arr(HOME[None].repeat(3, 0), ndim=(1, 2), fixed_axes=(1,))},
                call=lambda meth=meth, **kw: getattr(wam, meth)(**kw),
            )
        )
    add(
        Spec(
            "robotics.dh_transform",
            rb.dh_transform,
            {
                "theta": Arr(np.linspace(0, 1, 4)),
                "alpha": Real(0.5),
                "a": Real(0.1),
                "d": Real(0.2),
            },
        )
    )
    add(
        Spec(
            "robotics.analytic_ik",
            rb.analytic_ik,
            {
                "robot": Fixed(wam, "a robot object"),
                "X": Arr(Xw[:2] / 1000.0, ndim=(1, 2), fixed_axes=(1,)),
                "q_start": Arr(HOME, fixed_axes=(0,)),
                "damping": Real(1e-3, 0.0),
                "n_steps": Int(5, low=1),
                "tol": Real(1e-7, 0.0),
            },
        )
    )
    centre = Arr(np.array([0.45, 0.0, 0.3]), fixed_axes=(0,))
    add(
        Spec(
            "robotics.circle",
            rb.circle,
            {
                "n_points": Int(20, low=1, huge=10**6),
                "centre": centre,
                "radius": Real(0.1, 0.0, huge=True),
                "plane": Opt("xy", ("xy", "xz", "yz")),
            },
        )
    )
    add(
        Spec(
            "robotics.figure_eight",
            rb.figure_eight,
            {
                "n_points": Int(20, low=1, huge=10**6),
                "centre": centre,
                "size": Real(0.15, 0.0, huge=True),
                "plane": Opt("yz", ("xy", "xz", "yz")),
            },
        )
    )
    add(
        Spec(
            "robotics.trefoil_knot",
            rb.trefoil_knot,
            {
                "n_points": Int(20, low=1, huge=10**6),
                "centre": centre,
                "scale": Real(0.03, 0.0, huge=True),
            },
        )
    )
    for name in ("ForwardModelIK", "JointKernelSupportIK", "StructuredOutputGPIK"):
        cls = getattr(rb, name)
        xq = {"X": Arr(Xw[:3], fixed_axes=(1,), rows=True), "Q": Arr(Qw[:3], fixed_axes=(1,))}
        for meth in ("energy", "energy_gradient"):
            add(
                Spec(
                    f"robotics.{name}.{meth}",
                    getattr(cls, meth),
                    xq,
                    call=lambda name=name, meth=meth, **kw: getattr(_ik_models()[name], meth)(**kw),
                    sklearn=True,
                )
            )
        add(
            Spec(
                f"robotics.{name}.predict_trajectory",
                cls.predict_trajectory,
                # a (1, n_joints) posture is accepted as (n_joints,), as predict does
                {
                    "X": Arr(Xw[:3], fixed_axes=(1,)),
                    "q_start": Arr(Qw[0], ndim=(1, 2), fixed_axes=(0,)),
                },
                call=lambda name=name, **kw: _ik_models()[name].predict_trajectory(**kw),
                sklearn=True,
            )
        )
        add(
            Spec(
                f"robotics.{name}.solve",
                cls.solve,
                {
                    # the control loop's hot path: one row as (1, d) is accepted as (d,)
                    "x": Arr(Xw[0], ndim=(1, 2), fixed_axes=(0,)),
                    "q_start": Arr(Qw[0], ndim=(1, 2), fixed_axes=(0,)),
                    "max_iter": Int(5, low=1, huge=10**9),
                },
                call=lambda name=name, **kw: _ik_models()[name].solve(**kw),
            )
        )
        if hasattr(cls, "position_and_jacobian"):
            add(
                Spec(
                    f"robotics.{name}.position_and_jacobian",
                    cls.position_and_jacobian,
                    {"q": Arr(Qw[0], ndim=(1, 2), fixed_axes=(0,))},
                    call=lambda name=name, **kw: _ik_models()[name].position_and_jacobian(**kw),
                )
            )
    add(
        Spec(
            "robotics.LinearTaskAlignment.transform_latent",
            rb.LinearTaskAlignment.transform_latent,
            {"X": Arr(RNG.normal(size=(5, 3)), fixed_axes=(1,))},
            call=lambda X: _alignment().transform_latent(X),
            sklearn=True,
        )
    )

    # ------------------------------------------------------------------ sim
    add(Spec("sim.render_available", sim.render_available, {}))
    for fn in ("source_arm_spec",):
        add(
            Spec(
                f"sim.{fn}",
                getattr(sim, fn),
                {"timestep": Real(0.002, 0.0, include_low=False)},
                call=lambda fn=fn, **kw: getattr(sim, fn)(**kw).compile(),
            )
        )
    add(
        Spec(
            "sim.wam_spec",
            sim.wam_spec,
            {
                "ball": Opt("tendon", ("tendon", "chain")),
                "string_length": Real(0.2, 0.0, include_low=False),
                "ball_mass": Real(0.1, 0.0, include_low=False),
                "ball_radius": Real(0.025, 0.0, include_low=False),
                "n_segments": Int(3, low=1),
                "ball_damping": Real(0.02, 0.0),
                "timestep": Real(0.002, 0.0, include_low=False),
            },
            call=lambda **kw: sim.wam_spec(**kw).compile(),
        )
    )
    add(
        Spec(
            "sim.arm_spec",
            sim.arm_spec,
            {
                "dh": Arr(sim.SOURCE_ARM_DH, fixed_axes=(1,)),
                "joint_limits": Arr(sim.SOURCE_ARM_JOINT_LIMITS, fixed_axes=(0, 1), data=False),
                "torque_limits": Arr(sim.SOURCE_ARM_TORQUE_LIMITS, fixed_axes=(0,), data=False),
                "name": Fixed("arm", "a model name"),
                "inertials": Fixed(None),
                "damping": Real(0.0, 0.0),
                "armature": Real(0.0, 0.0),
                "frictionloss": Real(0.0, 0.0),
                "link_radius": Real(0.04, 0.0, include_low=False),
                "link_density": Real(2700.0, 0.0, include_low=False),
                "timestep": Real(0.002, 0.0, include_low=False),
            },
            call=lambda **kw: sim.arm_spec(**kw).compile(),
        )
    )
    add(
        Spec(
            "sim.make_simulation",
            sim.make_simulation,
            {
                "arm": Opt("wam", ("wam", "source")),
                "ball": Opt("tendon", ("tendon", "chain")),
                "timestep": Real(0.002, 0.0, include_low=False),
            },
        )
    )
    add(
        Spec(
            "sim.joint_jerk",
            sim.joint_jerk,
            {"Q": Arr(RNG.normal(size=(10, 3))), "dt": Real(0.01, 0.0, include_low=False)},
        )
    )
    orbit = {
        "angular_speed": Real(3.0, 0.0),  # 0 is the ball at rest
        "string_length": Real(0.2, 0.0, include_low=False),
        "drag": Real(0.02, 0.0),
        "ball_mass": Real(0.1, 0.0, include_low=False),
        "gravity": Real(9.81, 0.0, include_low=False),
    }
    add(
        Spec(
            "sim.conical_pendulum_orbit",
            sim.conical_pendulum_orbit,
            {"ball_radius": Real(0.1, 0.0)} | orbit,  # radius 0: the ball on the axis
            call=lambda **kw: _no_fold(sim.conical_pendulum_orbit(**kw)),
        )
    )
    add(
        Spec(
            "sim.prescribed_pivot_orbit",
            sim.prescribed_pivot_orbit,
            {
                "ball_radius": Real(0.1, 0.0, include_low=False),
                "period": Real(2.0, 0.0, include_low=False),
                "duration": Real(0.1, 0.0, include_low=False),
                "perturbation": Real(1e-3),
                "string_length": Real(0.2, 0.0, include_low=False),
                "ball_mass": Real(0.1, 0.0, include_low=False),
                "ball_radius_geom": Real(0.025, 0.0, include_low=False),
                "drag": Real(0.02, 0.0),
                "timestep": Real(0.002, 0.0, include_low=False),
                "sample_every": Real(0.05, 0.0, include_low=False),
            },
            call=lambda **kw: _no_fold(sim.prescribed_pivot_orbit(**kw)),
        )
    )
    ball = np.array([[0.2, 0.0, 0.0], [0.05, -0.1, 0.02]])
    add(
        Spec(
            "sim.string_pivot",
            sim.string_pivot,
            {
                "ball_position": Arr(ball, ndim=(1, 2), fixed_axes=(1,)),
                "ball_velocity": Arr(ball * 10, fixed_axes=(0, 1)),
                "ball_acceleration": Arr(ball * 100, fixed_axes=(0, 1)),
                "string_length": Real(0.2, 0.0, include_low=False),
                "drag": Real(0.02, 0.0),
                "ball_mass": Real(0.1, 0.0, include_low=False),
                "gravity": Real(9.81, 0.0, include_low=False),
            },
        )
    )
    add(
        Spec(
            "sim.KinematicModel",
            sim.KinematicModel,
            {"model": Fixed(_kin().model, "a MuJoCo model")},
        )
    )
    q7 = Arr(HOME, fixed_axes=(0,), data=False)
    km = sim.KinematicModel
    for meth in ("forward_kinematics", "jacobian", "position_and_jacobian", "gravity"):
        add(
            Spec(
                f"sim.KinematicModel.{meth}",
                getattr(km, meth),
                # forward_kinematics also takes a batch of postures (n, 7)
                {"q": Arr(HOME, ndim=(1, 2), fixed_axes=(0,), data=False)}
                if meth == "forward_kinematics"
                else {"q": q7},
                call=lambda meth=meth, **kw: getattr(_kin(), meth)(**kw),
            )
        )
    add(
        Spec(
            "sim.KinematicModel.inverse_dynamics",
            km.inverse_dynamics,
            {"q": q7, "qd": q7, "qdd": q7},
            call=lambda **kw: _kin().inverse_dynamics(**kw),
        )
    )
    add(
        Spec(
            "sim.HangingBallModel",
            sim.HangingBallModel,
            {"model": Fixed(_kin()), "string_length": Real(0.2, 0.0, include_low=False)},
            call=lambda **kw: sim.HangingBallModel(**kw).position_and_jacobian(HOME),
        )
    )
    add(
        Spec(
            "sim.HangingBallModel.position_and_jacobian",
            sim.HangingBallModel.position_and_jacobian,
            {"q": q7},
            call=lambda q: sim.HangingBallModel(_kin()).position_and_jacobian(q),
        )
    )
    add(
        Spec(
            "sim.ConicalPendulumModel",
            sim.ConicalPendulumModel,
            # the speed is signed (its sign is the sense of rotation; 0 the hanging ball)
            {"model": Fixed(_kin()), "centre": centre} | orbit | {"angular_speed": Real(3.0)},
            call=lambda **kw: sim.ConicalPendulumModel(**kw).position_and_jacobian(HOME),
        )
    )
    for meth, arg in (("ball_position", "p"), ("position_and_jacobian", "q")):
        add(
            Spec(
                f"sim.ConicalPendulumModel.{meth}",
                getattr(sim.ConicalPendulumModel, meth),
                {
                    arg: Arr(np.array([0.5, 0.1, 0.4]), fixed_axes=(0,), data=False)
                    if arg == "p"
                    else q7
                },
                call=lambda meth=meth, **kw: getattr(
                    sim.ConicalPendulumModel(_kin(), (0.45, 0.0, 0.1), 3.0), meth
                )(**kw),
            )
        )
    gains = {"kp": Real(100.0, 0.0), "kd": Real(10.0, 0.0)}
    for cls in (sim.PDController, sim.ComputedTorqueController):
        add(
            Spec(
                f"sim.{cls.__name__}",
                cls,
                {"model": Fixed(_kin())} | gains,
                call=lambda cls=cls, **kw: cls(**kw)(HOME, 0 * HOME, HOME, 0 * HOME),
            )
        )
        add(
            Spec(
                f"sim.{cls.__name__}.__call__",
                cls.__call__,
                {"q": q7, "qd": q7, "q_des": q7, "qd_des": q7, "qdd_des": q7},
                call=lambda cls=cls, **kw: cls(_kin())(**kw),
            )
        )
    add(
        Spec(
            "sim.DampedLeastSquaresIK",
            sim.DampedLeastSquaresIK,
            {
                "model": Fixed(_kin()),
                "damping": Real(1e-3, 0.0, include_low=False),
                "n_iter": Int(2, low=1),
                "active_joints": Arr(np.array([0, 1, 2, 3]), data=False),
                "posture_weight": Real(0.0, 0.0),
                "joint_limits": Fixed(None),
                "home": Arr(HOME, fixed_axes=(0,), data=False),
                "home_gain": Real(0.01, 0.0, 1.0),
            },
            call=lambda **kw: sim.DampedLeastSquaresIK(**kw).solve(
                _kin().forward_kinematics(HOME), HOME
            ),
        )
    )
    add(
        Spec(
            "sim.DampedLeastSquaresIK.solve",
            sim.DampedLeastSquaresIK.solve,
            {"x": Arr(np.array([0.45, 0.0, 0.3]), fixed_axes=(0,)), "q": q7},
            call=lambda **kw: sim.DampedLeastSquaresIK(_kin()).solve(**kw),
        )
    )
    add(
        Spec(
            "sim.LearnedIK",
            sim.LearnedIK,
            {"model": Fixed(_ik_models()["JointKernelSupportIK"]), "max_iter": Int(5, low=1)},
            call=lambda **kw: sim.LearnedIK(**kw).solve(Xw[0], Qw[0]),
        )
    )
    add(
        Spec(
            "sim.LearnedIK.solve",
            sim.LearnedIK.solve,
            {"x": Arr(Xw[0], fixed_axes=(0,)), "q": Arr(Qw[0], fixed_axes=(0,))},
            call=lambda **kw: sim.LearnedIK(_ik_models()["JointKernelSupportIK"], max_iter=5).solve(
                **kw
            ),
        )
    )
    ref_args = {
        "shape": Opt("circle", ("figure_eight", "circle", "trefoil")),
        "period": Real(4.0, 0.0, include_low=False),
        "centre": centre,
        "size": Real(0.1, 0.0),  # size 0 holds the centre
        "plane": Opt("xy", ("xy", "xz", "yz")),
        "ramp_in": Real(0.5, 0.0),
        "start_period": Fixed(None),
        "speed_ramp": Fixed(None),
    }
    add(
        Spec(
            "sim.TaskReference",
            sim.TaskReference,
            ref_args,
            call=lambda **kw: sim.TaskReference(**kw).position(np.linspace(0, 1, 5)),
        )
    )
    for meth in ("phase", "angular_speed", "position", "velocity"):
        add(
            Spec(
                f"sim.TaskReference.{meth}",
                getattr(sim.TaskReference, meth),
                {"t": Arr(np.linspace(0, 1, 5), ndim=(0, 1))},
                call=lambda meth=meth, **kw: getattr(
                    sim.TaskReference(
                        "circle", start_period=8.0, speed_ramp=(0.0, 1.0), ramp_in=0.5
                    ),
                    meth,
                )(**kw),
            )
        )

    def _log():
        s = _sim()
        s.reset(HOME)
        ik = sim.DampedLeastSquaresIK(_kin())
        ref = sim.TaskReference("circle", centre=(0.45, 0.0, 0.3))
        return sim.track(s, ik, sim.PDController(_kin()), ref.position, 0.02, record_every=1)

    log_fields = {
        f: Fixed(None, "a record of a run (built by track)")
        for f in (
            "t",
            "x_des",
            "ee",
            "q",
            "q_des",
            "tau",
            "ik_time",
            "ball",
            "max_target_step",
            "extra",
        )
    }
    add(Spec("sim.TrackingLog", sim.TrackingLog, log_fields, call=lambda **kw: _log()))
    for meth in ("errors_mm", "summary"):
        add(
            Spec(
                f"sim.TrackingLog.{meth}",
                getattr(sim.TrackingLog, meth),
                {"point": Opt("ee", ("ee", "ball")), "start": Real(0.0, 0.0)},
                call=lambda meth=meth, **kw: getattr(_log(), meth)(**kw),
            )
        )
    add(
        Spec(
            "sim.track",
            sim.track,
            {
                "sim": Fixed(None, "a simulation (built per call)"),
                "ik": Fixed(None, "an IK object"),
                "controller": Fixed(None, "a controller"),
                "target": Fixed(None, "a callable"),
                "duration": Real(0.02, 0.0, include_low=False),
                "q_start": Arr(HOME, fixed_axes=(0,), data=False),
                "ik_every": Int(1, low=1),
                "on_tick": Fixed(None),
                "max_joint_speed": Real(3.0, 0.0, include_low=False),
                "record_every": Int(1, low=1),
            },
            call=lambda sim_=None, **kw: _track(**kw),
        )
    )

    def _track(sim=None, ik=None, controller=None, target=None, on_tick=None, **kw):
        import npml.sim as m

        s = _sim()
        s.reset(HOME)
        ref = m.TaskReference("circle", centre=(0.45, 0.0, 0.3))
        return m.track(
            s, m.DampedLeastSquaresIK(_kin()), m.PDController(_kin()), ref.position, **kw
        )

    specs[-1].call = _track

    def _babble(sim=None, controller=None, rng=None, **kw):
        import npml.sim as m

        s = _sim("tendon") if kw.get("point") == "ball" else _sim()
        s.reset(HOME)
        return m.motor_babbling(s, m.PDController(_kin()), rng=np.random.default_rng(0), **kw)

    add(
        Spec(
            "sim.motor_babbling",
            sim.motor_babbling,
            {
                "sim": Fixed(None, "a simulation (built per call)"),
                "controller": Fixed(None, "a controller"),
                "duration": Real(0.05, 0.0, include_low=False),
                "rng": Fixed(None, "a Generator"),
                "q_home": Arr(HOME, fixed_axes=(0,), data=False),
                "spread": Real(0.3, 0.0),
                "mode": Opt("targets", ("targets", "walk")),
                "hold": Real(0.02, 0.0, include_low=False),
                "walk_step": Real(0.02, 0.0),
                "record_every": Int(5, low=1),
                "point": Opt("ee", ("ee", "ball")),
            },
            call=_babble,
        )
    )

    def _sim_call(meth, **kw):
        s = _sim("tendon")
        s.reset(HOME)
        return getattr(s, meth)(**kw)

    add(Spec("sim.ArmSimulation", sim.ArmSimulation, {"model": Fixed(_kin().model)}))
    add(
        Spec(
            "sim.ArmSimulation.reset",
            sim.ArmSimulation.reset,
            {"q": q7, "qd": q7},
            call=lambda **kw: _sim_call("reset", **kw),
        )
    )
    add(
        Spec(
            "sim.ArmSimulation.step",
            sim.ArmSimulation.step,
            {"tau": Arr(np.zeros(7), fixed_axes=(0,), data=False), "n_steps": Int(2, low=1)},
            call=lambda **kw: _sim_call("step", **kw),
        )
    )
    add(
        Spec(
            "sim.ArmSimulation.render",
            sim.ArmSimulation.render,
            {"width": Int(32, low=1), "height": Int(24, low=1)},
            call=lambda **kw: (
                _sim_call("render", **kw) if sim.render_available() else _no_render(**kw)
            ),
        )
    )
    for meth in (
        "ee_position",
        "ee_jacobian",
        "ee_velocity",
        "ball_position",
        "ball_velocity",
        "string_length",
        "check_state",
    ):
        add(
            Spec(
                f"sim.ArmSimulation.{meth}",
                getattr(sim.ArmSimulation, meth),
                {},
                call=lambda meth=meth: _sim_call(meth),
            )
        )

    def _learner(**kw):
        from npml.robotics import ForwardModelIK

        s = _sim("tendon")
        s.reset(HOME)
        learner = sim.OnlineForwardLearner(ForwardModelIK(_sogp_regressor()), **kw)
        for tick in range(1, 41):
            s.step(np.zeros(7))
            learner(tick, s, HOME)
        return learner.times_

    add(
        Spec(
            "sim.OnlineForwardLearner",
            sim.OnlineForwardLearner,
            {
                "model": Fixed(None, "an on-line estimator"),
                "point": Opt("ball", ("ball", "ee")),
                "sample_every": Int(5, low=1),
                "fit_every": Int(10, low=1),
                "batch": Int(1, low=1),
                "phase": Fixed(None),
                "window": Real(3.0, 0.0, include_low=False),
                "phase_tolerance": Real(0.235, 0.0, include_low=False),
                "record_every": Int(20, low=1),
            },
            call=lambda model=None, phase=None, **kw: _learner(**kw),
        )
    )
    add(
        Spec(
            "sim.OnlineForwardLearner.__call__",
            sim.OnlineForwardLearner.__call__,
            {"tick": Int(5, low=0), "sim": Fixed(None), "q_des": q7},
            call=lambda tick, sim=None, q_des=None: _learner_call(tick, q_des),
        )
    )

    def _learner_call(tick, q_des):
        from npml.robotics import ForwardModelIK

        s = _sim("tendon")
        s.reset(HOME)
        learner = sim.OnlineForwardLearner(ForwardModelIK(_sogp_regressor()), fit_every=5)
        return learner(tick, s, q_des)

    # ------------------------------------------------------------------ envs
    add(Spec("envs.register_environments", envs.register_environments, {}))
    # rl environments (report §2)
    maze_args = {
        # one rectangle may be given as a flat (4,) row; no walls at all is a valid maze
        "walls": Arr(
            np.array([[0.45, 0.0, 0.55, 0.75]]),
            ndim=(1, 2),
            fixed_axes=(1,),
            data=False,
            empty=False,
        ),
        "goal": Arr(np.array([0.9, 0.1]), fixed_axes=(0,), data=False),
        "goal_radius": Real(0.1, 0.0, include_low=False),
        "step_size": Real(0.05, 0.0, include_low=False),
        "start": Opt("fixed", ("fixed", "uniform")),
        "start_position": Arr(np.array([0.1, 0.1]), fixed_axes=(0,), data=False),
        "action_noise": Real(0.0, 0.0),
    }
    add(
        Spec(
            "envs.MazeEnv",
            envs.MazeEnv,
            maze_args,
            call=lambda **kw: _step(envs.MazeEnv(**kw), np.array([1.0, 0.0])),
        )
    )
    P = np.array([[0.1, 0.1], [0.5, 0.9], [0.8, 0.2]])
    for meth in ("in_wall", "at_goal", "geodesic_distance", "optimal_value"):
        args = {"P": Arr(P, fixed_axes=(1,), empty=False)}  # an empty batch is valid
        if meth == "geodesic_distance":
            args |= {"grid": Int(41, low=2, huge=10**6)}
        if meth == "optimal_value":
            args |= {"discount": Real(0.95, 0.0, 1.0)}
        add(
            Spec(
                f"envs.MazeEnv.{meth}",
                getattr(envs.MazeEnv, meth),
                args,
                call=lambda meth=meth, **kw: getattr(envs.MazeEnv(), meth)(**kw),
            )
        )
    add(
        Spec(
            "envs.MazeEnv.next_positions",
            envs.MazeEnv.next_positions,
            # empty batches are valid (the maze experiments step the live subset)
            {
                "P": Arr(P, fixed_axes=(1,), rows=True, empty=False),
                "A": Arr(P - 0.5, fixed_axes=(1,), empty=False),
            },
            call=lambda **kw: envs.MazeEnv().next_positions(**kw),
        )
    )
    add(
        Spec(
            "envs.MazeEnv.sample_free",
            envs.MazeEnv.sample_free,
            # n = 0 is valid (no points)
            {"n": Int(5, low=0, huge=10**9), "rng": Fixed(np.random.default_rng(0), "a Generator")},
            call=lambda **kw: envs.MazeEnv().sample_free(**kw),
        )
    )
    env_actions = {
        "MazeEnv": np.array([1.0, 0.0]),
        "LinearQuadraticEnv": np.array([0.2]),
        "PendulumSwingUpEnv": np.array([0.5]),
    }
    for cls_name, act in env_actions.items():
        cls = getattr(envs, cls_name)
        add(
            Spec(
                f"envs.{cls_name}.reset",
                cls.reset,
                {"seed": Fixed(0, "a seed"), "options": Fixed(None, "None or a dict")},
                call=lambda cls=cls, **kw: cls().reset(**kw)[0],
            )
        )
        if cls_name != "PendulumSwingUpEnv":  # its step is gymnasium's Pendulum's
            add(
                Spec(
                    f"envs.{cls_name}.step",
                    cls.step,
                    {"action": Arr(act, fixed_axes=(0,), data=False)},
                    call=lambda cls=cls, **kw: _step(cls(), **kw),
                )
            )
    add(
        Spec(
            "envs.LinearQuadraticEnv",
            envs.LinearQuadraticEnv,
            {
                "task": Fixed(None, "None or a LinearQuadraticTask"),
                "start_std": Real(1.0, 0.0),
                "action_bound": Real(10.0, 0.0, include_low=False),
            },
            call=lambda **kw: _step(envs.LinearQuadraticEnv(**kw), np.array([0.2])),
        )
    )
    add(
        Spec(
            "envs.PendulumSwingUpEnv",
            envs.PendulumSwingUpEnv,
            {
                "render_mode": Fixed(None, "gymnasium's render mode"),
                "g": Real(10.0, 0.0, include_low=False),
                "jitter": Real(0.05, 0.0),
            },
            call=lambda **kw: _step(envs.PendulumSwingUpEnv(**kw), np.array([0.5])),
        )
    )

    # ------------------------------------------------------------------ input_noise
    add(
        Spec(
            "input_noise.check_input_noise",
            inn.check_input_noise,
            {
                "input_noise": Arr(np.array([0.1, 0.2]), ndim=(0, 1, 2), fixed_axes=(0,)),
                "n_features": Int(2, low=1),
            },
        )
    )
    add(
        Spec(
            "input_noise.extrapolate",
            inn.extrapolate,
            {
                "lambdas": Arr(np.array([0.0, 0.5, 1.0, 2.0]), rows=True),
                "values": Arr(
                    np.array([[1.0, 2.0], [1.2, 2.1], [1.5, 2.3], [2.0, 2.8]]), ndim=(1, 2)
                ),
                "kind": Opt("quadratic", ("quadratic", "linear", "rational")),
                "at": Real(-1.0, huge=True),
            },
        )
    )
    add(
        Spec(
            "input_noise.fit_gp_hyperparameters",
            inn.fit_gp_hyperparameters,
            {
                "kernel": kern,
                "X": Arr(X2, rows=True),
                "y": Arr(Y1),
                "noise_level": Real(0.1, 0.0, include_low=False),
                "noise_level_bounds": Fixed((1e-6, 10.0), "a pair"),
                "alpha": Real(1e-10, 0.0),
                "n_restarts": Int(0, low=0),
                "random_state": Fixed(0, "a seed"),
            },
        )
    )
    add(
        Spec(
            "input_noise.GPHyperparameters",
            inn.GPHyperparameters,
            {
                "kernel": kern,
                "log_marginal_likelihood": Fixed(0.0, "a record"),
                "n_evaluations": Fixed(1, "a record"),
            },
        )
    )
    sigma = Arr(np.diag([0.01, 0.02]), fixed_axes=(0, 1))
    add(
        Spec(
            "input_noise.kernel_hessian_trace",
            inn.kernel_hessian_trace,
            {
                "kernel": kern,
                "X": Arr(X2[:5], fixed_axes=(1,)),
                "Y": Arr(X2[:4], fixed_axes=(1,)),
                "Sigma": sigma,
            },
        )
    )
    add(
        Spec(
            "input_noise.radial_hessian_trace",
            inn.radial_hessian_trace,
            {
                "profile": Opt("matern52", ("rbf", "matern12", "matern32", "matern52", "rq")),
                "length_scale": Real(0.7, 0.0, include_low=False),
                "X": Arr(X2[:5], fixed_axes=(1,)),
                "Y": Arr(X2[:4], fixed_axes=(1,)),
                "Sigma": sigma,
                "extra": Real(0.0),
            },
        )
    )
    add(
        Spec(
            "input_noise.mlp_hessian",
            inn.mlp_hessian,
            {"mlp": Fixed(_mlp()), "X": Arr(X2[:4], fixed_axes=(1,))},
        )
    )
    add(
        Spec(
            "input_noise.model_hessian",
            inn.model_hessian,
            {"model": Fixed(_gp()), "X": Arr(X2[:4], fixed_axes=(1,))},
        )
    )
    add(
        Spec(
            "input_noise.model_hessian_trace",
            inn.model_hessian_trace,
            {
                "model": Fixed(_gp()),
                "X": Arr(X2[:4], fixed_axes=(1,)),
                "input_noise": Arr(np.array([0.1, 0.2]), ndim=(0, 1, 2), fixed_axes=(0,)),
            },
        )
    )
    add(
        Spec(
            "input_noise.HessianCorrectedRegressor.correction",
            inn.HessianCorrectedRegressor.correction,
            {"X": Arr(X2[:4], fixed_axes=(1,))},
            call=lambda X: _hcr().correction(X),
            sklearn=True,
        )
    )
    add(
        Spec(
            "input_noise.SIMEXRegressor.predict_curves",
            inn.SIMEXRegressor.predict_curves,
            {"X": Arr(X2[:4], fixed_axes=(1,)), "return_std": Fixed(True, "a flag")},
            call=lambda **kw: _simex().predict_curves(**kw),
            sklearn=True,
        )
    )

    # ------------------------------------------------------------------ hashing
    codes = _codes()
    add(
        Spec(
            "hashing.pack_bits",
            h.pack_bits,
            {"bits": Bools(RNG.integers(0, 2, (4, 16)).astype(bool), length=False)},
        )
    )
    add(
        Spec(
            "hashing.unpack_bits",
            h.unpack_bits,
            {
                "codes": Arr(codes[:4], data=False, nan=False, empty=False),
                "n_bits": Int(16, low=1, high=16),
            },
        )
    )
    add(
        Spec(
            "hashing.sharded_search",
            h.sharded_search,
            {
                "codes": Fixed(None, "a dask array (built per call)"),
                "queries": Arr(codes[:3], fixed_axes=(1,), data=False, nan=False, empty=False),
                "k": Int(4, low=1, huge=10**8),
                "n_bits": Int(16, low=1),
                "ids": Fixed(None),
                "n_jobs": Fixed(None, "checked by effective_n_jobs"),
            },
            call=lambda codes=None, ids=None, **kw: h.sharded_search(_dask_codes(), **kw),
        )
    )
    code_arr = Arr(codes[:3], fixed_axes=(1,), data=False, nan=False)
    for cls_name in ("HammingIndex", "HammingMultiIndex"):
        cls = getattr(h, cls_name)
        huge = 10**6 if cls_name == "HammingIndex" else None  # the multi-index needs n_tables
        ctor = {
            "n_bits": Int(16, low=1, huge=huge),
            "n_jobs": Fixed(None, "checked by effective_n_jobs"),
            "n_threads": Fixed("deprecated"),
        }
        if cls_name == "HammingMultiIndex":
            ctor["n_tables"] = Int(2, low=1, high=16)
        add(
            Spec(
                f"hashing.{cls_name}",
                cls,
                ctor,
                call=lambda cls=cls, **kw: (
                    cls(**kw).search(np.zeros((1, 2), np.uint8), 1)
                    if kw["n_bits"] == 16
                    else cls(**kw)
                ),
            )
        )
        add(
            Spec(
                f"hashing.{cls_name}.add",
                cls.add,
                {"codes": code_arr, "ids": Arr(np.array([100, 101, 102]), data=False)},
                call=lambda cls_name=cls_name, **kw: _index(cls_name).add(**kw),
            )
        )
        add(
            Spec(
                f"hashing.{cls_name}.remove_ids",
                cls.remove_ids,
                {"ids": Arr(np.array([1, 2]), data=False, empty=False, ndim=(0, 1))},
                call=lambda cls_name=cls_name, **kw: _index(cls_name).remove_ids(**kw),
            )
        )
        add(
            Spec(
                f"hashing.{cls_name}.reconstruct",
                cls.reconstruct,
                {"ids": Arr(np.array([1, 2]), data=False, ndim=(0, 1), empty=False)},
                call=lambda cls_name=cls_name, **kw: _index(cls_name).reconstruct(**kw),
            )
        )
        add(
            Spec(
                f"hashing.{cls_name}.search",
                cls.search,
                {
                    "queries": Arr(
                        codes[:3], ndim=(1, 2), fixed_axes=(1,), data=False, nan=False, empty=False
                    ),
                    "k": Int(4, low=1, huge=10**8),
                },
                call=lambda cls_name=cls_name, **kw: _index(cls_name).search(**kw),
            )
        )
        add(
            Spec(
                f"hashing.{cls_name}.range_search",
                cls.range_search,
                {
                    "queries": Arr(
                        codes[:3], ndim=(1, 2), fixed_axes=(1,), data=False, nan=False, empty=False
                    ),
                    "radius": Int(3, low=0, huge=10**8),
                },
                call=lambda cls_name=cls_name, **kw: _index(cls_name).range_search(**kw),
            )
        )
        add(
            Spec(
                f"hashing.{cls_name}.reset",
                cls.reset,
                {},
                call=lambda cls_name=cls_name: _index(cls_name).reset(),
            )
        )
        add(
            Spec(
                f"hashing.{cls_name}.save",
                cls.save,
                {"path": Fixed(None, "a path (a temporary file)")},
                call=lambda cls_name=cls_name, path=None: _save(cls_name),
            )
        )
        if hasattr(cls, "to_faiss") and "to_faiss" in vars(cls):
            add(
                Spec(
                    f"hashing.{cls_name}.to_faiss",
                    cls.to_faiss,
                    {},
                    call=lambda cls_name=cls_name: _index(cls_name).to_faiss(),
                )
            )
    for enc in (
        "RandomHyperplaneLSH",
        "PCAHashing",
        "ITQ",
        "SpectralHashing",
        "LinearSpectralHashing",
        "KernelLSH",
    ):
        for meth in ("project", "encode"):
            add(
                Spec(
                    f"hashing.BaseBinaryEncoder.{meth}[{enc}]",
                    getattr(h.BaseBinaryEncoder, meth),
                    {"X": Arr(X6[:5], fixed_axes=(1,))},
                    call=lambda enc=enc, meth=meth, **kw: getattr(_encoder(enc), meth)(**kw),
                    sklearn=True,
                )
            )
    add(
        Spec(
            "hashing.HashingNearestNeighbors.kneighbors",
            h.HashingNearestNeighbors.kneighbors,
            {
                "X": Arr(X2[:4], fixed_axes=(1,)),
                "n_neighbors": Int(3, low=1, huge=10**8),
                "return_distance": Fixed(True, "a flag"),
            },
            call=lambda **kw: _hnn().kneighbors(**kw),
            sklearn=True,
        )
    )

    # ------------------------------------------------------------------ estimators' fit
    # test_common.py runs scikit-learn's checks; here the extreme-scale data of issue 10
    # (values near 1e300 and 1e-300) that must give finite output or a clear error
    for enc in (
        "RandomHyperplaneLSH",
        "PCAHashing",
        "ITQ",
        "SpectralHashing",
        "LinearSpectralHashing",
        "KernelLSH",
    ):
        add(
            Spec(
                f"hashing.{enc}.fit",
                getattr(h, enc).fit,
                {"X": Arr(X6), "y": Fixed(None)},
                call=lambda X, y=None, enc=enc: _clone(_encoder(enc)).fit(X).project(X),
                sklearn=True,
            )
        )
    add(
        Spec(
            "hashing.HashingNearestNeighbors.fit",
            h.HashingNearestNeighbors.fit,
            {"X": Arr(X2), "y": Fixed(None)},
            call=lambda X, y=None: _clone(_hnn()).fit(X).kneighbors(X[:3]),
            sklearn=True,
        )
    )
    xw, qw = b.target[:30] / 1000.0, b.data[:30]  # positions in metres, postures in rad
    for name in ("ForwardModelIK", "JointKernelSupportIK", "StructuredOutputGPIK"):
        add(
            Spec(
                f"robotics.{name}.fit",
                getattr(rb, name).fit,
                {"X": Arr(xw, rows=True), "y": Arr(qw)},
                call=lambda X, y, name=name: (
                    getattr(rb, name)(max_search_iter=10).fit(X, y).predict(X[:2])
                ),
                sklearn=True,
            )
        )
    add(
        Spec(
            "robotics.LinearTaskAlignment.fit",
            rb.LinearTaskAlignment.fit,
            {"X": Arr(xw, rows=True), "y": Arr(qw)},
            call=lambda X, y: rb.LinearTaskAlignment(2).fit(X, y).predict(X[:3]),
            sklearn=True,
        )
    )
    for name in ("NIGPRegressor", "SIMEXRegressor"):
        add(
            Spec(
                f"input_noise.{name}.fit",
                getattr(inn, name).fit,
                {"X": Arr(X2, rows=True), "y": Arr(Y1)},
                call=lambda X, y, name=name: (
                    _noise_model(name).fit(X, y).predict(X[:3], return_std=True)
                ),
                sklearn=True,
            )
        )

    # ------------------------------------------------------------------ semi_supervised
    Xs = np.vstack([RNG.normal(size=(15, 2)), RNG.normal(size=(15, 2)) + 4])
    ys = np.repeat([0, 1], 15)
    W = ss.rbf_graph(Xs[:8], 0.5)
    add(
        Spec(
            "semi_supervised.knn_graph",
            ss.knn_graph,
            {
                "X": Arr(Xs),
                "n_neighbors": Int(3, low=1, huge=10**8),
                "weights": Opt("rbf", ("connectivity", "rbf")),
                "gamma": Real(0.5, 0.0, include_low=False),
                "algorithm": Opt(
                    "kd_tree", ("auto", "kd_tree", "ball_tree", "brute", "nn_descent")
                ),
                "random_state": Fixed(0, "a seed"),
                "n_jobs": Fixed(None, "checked by effective_n_jobs"),
            },
        )
    )
    add(
        Spec(
            "semi_supervised.epsilon_graph",
            ss.epsilon_graph,
            {
                "X": Arr(Xs),
                "radius": Real(1.0, 0.0, include_low=False, huge=True),
                "weights": Opt("rbf", ("connectivity", "rbf")),
                "gamma": Real(0.5, 0.0, include_low=False),
            },
        )
    )
    add(
        Spec(
            "semi_supervised.rbf_graph",
            ss.rbf_graph,
            {
                "X": Arr(Xs[:8], fixed_axes=(1,)),
                "gamma": Real(0.5, 0.0, include_low=False),
                "Y": Arr(Xs[:5], fixed_axes=(1,)),
            },
        )
    )
    add(
        Spec(
            "semi_supervised.affinity_matrix",
            ss.affinity_matrix,
            {
                "X": Arr(Xs),
                "kernel": Opt("knn", ("knn", "rbf")),
                "n_neighbors": Int(3, low=1, huge=10**8),
                "gamma": Real(0.5, 0.0, include_low=False),
                "knn_algorithm": Opt(
                    "kd_tree", ("auto", "kd_tree", "ball_tree", "brute", "nn_descent")
                ),
                "random_state": Fixed(0, "a seed"),
                "n_jobs": Fixed(None, "checked by effective_n_jobs"),
            },
        )
    )
    add(
        Spec(
            "semi_supervised.graph_laplacian",
            ss.graph_laplacian,
            {"W": Arr(W, fixed_axes=(1,)), "normalized": Fixed(True, "a flag")},
        )
    )
    add(
        Spec(
            "semi_supervised.class_similarity",
            ss.class_similarity,
            {
                "X": Arr(Xs, rows=True),
                "y": Arr(ys, data=False, nan=False),
                "classes": Arr(np.array([0, 1]), data=False, nan=False),
                "kind": Opt("centers", ("centers", "svm-margin")),
            },
        )
    )
    add(
        Spec(
            "semi_supervised.spectral_code_matrix",
            ss.spectral_code_matrix,
            {
                "A": Arr(
                    np.array([[0.0, 1.0, 0.2], [1.0, 0.0, 0.5], [0.2, 0.5, 0.0]]), fixed_axes=(1,)
                )
            },
        )
    )
    add(
        Spec(
            "semi_supervised.make_propagation_workload",
            ss.make_propagation_workload,
            {
                "kind": Opt("blobs", ss.PROPAGATION_WORKLOADS),
                "n_samples": Int(100, low=10),
                "label_fraction": Real(0.1, 0.0, 1.0, include_low=False),
                "random_state": Fixed(0, "a seed"),
            },
        )
    )
    add(
        Spec(
            "semi_supervised.resolve_knn_algorithm",
            ss.resolve_knn_algorithm,
            {
                "algorithm": Opt("auto", ("auto", "kd_tree", "ball_tree", "brute", "nn_descent")),
                "n_samples": Int(100, low=1),
                "n_features": Int(3, low=1),
                "sparse": Fixed(False, "a flag"),
                "exact_cost": Real(1e4, 0.0),
                "n_jobs": Int(1, low=1),
            },
        )
    )
    add(Spec("semi_supervised.sparse_exact_cost", ss.sparse_exact_cost, {"X": Arr(Xs)}))
    add(
        Spec(
            "semi_supervised.LaplacianRLS.fit_targets",
            ss.LaplacianRLS.fit_targets,
            {
                "X": Arr(Xs, fixed_axes=(1,), rows=True),
                "Y": Arr(np.where(ys == 0, -1.0, 1.0)[:, None], ndim=(1, 2)),
                "labelled": Bools(np.arange(30) % 5 == 0),
            },
            call=lambda **kw: (
                ss.LaplacianRLS(n_neighbors=3).fit_targets(**kw).decision_function(Xs[:3])
            ),
            sklearn=True,
        )
    )

    # ------------------------------------------------------------------ datasets
    add(
        Spec(
            "datasets.make_sinc",
            ds.make_sinc,
            {
                "n_samples": Int(50, low=1),
                "noise": Real(0.05, 0.0),
                "low": Real(-6.0),
                "high": Real(6.0),
                "random_state": Fixed(0, "a seed"),
            },
        )
    )
    add(
        Spec(
            "datasets.make_wam_kinematics",
            ds.make_wam_kinematics,
            {
                "n_samples": Int(50, low=1),
                "random_state": Fixed(0, "a seed"),
                "range_fraction": Real(0.5, 0.0, 1.0, include_low=False),
            },
        )
    )
    add(
        Spec(
            "datasets.make_stream",
            ds.make_stream,
            {
                "kind": Opt("random_walk", tuple(ds.STREAM_KINDS)),
                "n_samples": Int(50, low=1),
                "n_features": Int(2, low=1),
                "noise": Real(0.05, 0.0),
                "random_state": Fixed(0, "a seed"),
            },
        )
    )
    for fn in ("load_auto_mpg", "load_boston", "load_concrete"):
        add(Spec(f"datasets.{fn}", getattr(ds, fn), {}))
    add(
        Spec(
            "datasets.load_cpu_performance",
            ds.load_cpu_performance,
            {"include_estimate": Fixed(True, "a flag")},
        )
    )
    add(
        Spec(
            "datasets.load_rdataset",
            ds.load_rdataset,
            {
                "package": Opt("datasets", ("datasets", "MASS")),
                "item": Opt("mtcars", ("mtcars",)),
                "target": Opt("mpg", ("mpg", "hp")),
                "drop": Fixed(("cyl",), "column names"),
            },
        )
    )
    add(
        Spec(
            "datasets.load_sslbook",
            ds.load_sslbook,
            {
                "name": Opt("g241c", tuple(ds.SSL_BOOK_SETS)),
                "split": Int(0, low=0, high=11),
                "n_labels": Fixed(10, "10 or 100"),
            },
        )
    )

    # ------------------------------------------------------------------ utils
    add(Spec("utils.all_estimators", ut.all_estimators, {}))
    add(
        Spec(
            "utils.effective_n_jobs",
            ut.effective_n_jobs,
            {"n_jobs": Fixed(2, "None or an int"), "name": Fixed("n_jobs", "the argument's name")},
        )
    )
    add(
        Spec(
            "utils.check_array_arg",
            ut.check_array_arg,
            {
                "value": Arr(X2[:3], data=False, ndim=(2,), fixed_axes=(1,)),
                "name": Fixed("value", "the argument's name"),
                "ndim": Fixed(2),
                "shape": Fixed((None, 2)),
                "dtype": Fixed(np.float64),
                "finite": Fixed(True),
                "allow_empty": Fixed(False),
                "max_abs": Fixed(None),
            },
        )
    )
    add(
        Spec(
            "utils.check_bool_array_arg",
            ut.check_bool_array_arg,
            {
                "value": Bools(np.array([True, False]), length=False),
                "name": Fixed("value"),
                "ndim": Fixed(1),
            },
        )
    )
    add(
        Spec(
            "utils.check_int_arg",
            ut.check_int_arg,
            {
                "value": Int(3, low=1, high=5),
                "name": Fixed("value"),
                "low": Fixed(1),
                "high": Fixed(5),
            },
        )
    )
    add(
        Spec(
            "utils.check_scalar_arg",
            ut.check_scalar_arg,
            {
                "value": Real(0.5, 0.0, 1.0, include_low=False),
                "name": Fixed("value"),
                "low": Fixed(0.0),
                "high": Fixed(1.0),
                "include_low": Fixed(False),
                "include_high": Fixed(True),
            },
        )
    )
    add(
        Spec(
            "utils.check_option",
            ut.check_option,
            {
                "value": Opt("linear", ("linear", "rational")),
                "name": Fixed("value"),
                "options": Fixed(("linear", "rational")),
            },
        )
    )
    add(
        Spec(
            "utils.check_same_length",
            ut.check_same_length,
            {},
            call=lambda: ut.check_same_length(a=[1, 2], b=[3, 4]),
        )
    )
    return specs


def _no_fold(out):
    # "fold_radius" is NaN by design where the orbit has no fold
    if isinstance(out, dict):
        return {k: _no_fold(v) for k, v in out.items() if k != "fold_radius"}
    return out


def _no_render(width, height):
    from npml.utils import check_int_arg

    return check_int_arg(width, "width", low=1), check_int_arg(height, "height", low=1)


@functools.cache
def _sogp_regressor():
    from npml.gaussian_process import SparseOnlineGPRegressor

    return SparseOnlineGPRegressor(K.RBF(0.5), capacity=20)


@functools.cache
def _hcr():
    from npml.input_noise import HessianCorrectedRegressor

    return HessianCorrectedRegressor(_gp(), input_noise=0.1).fit(X2, Y1)


@functools.cache
def _simex():
    from npml.input_noise import SIMEXRegressor

    est = GaussianProcessRegressor(K.RBF(0.7) + K.WhiteKernel(1e-2), optimizer=None)
    return SIMEXRegressor(est, input_noise=0.1, n_replicates=2, random_state=0).fit(X2, Y1)


def _clone(est):
    from sklearn.base import clone

    return clone(est)


def _noise_model(name):
    from npml.input_noise import NIGPRegressor, SIMEXRegressor

    if name == "NIGPRegressor":
        return NIGPRegressor(n_iter=1, max_optimizer_iter=20)
    est = GaussianProcessRegressor(K.RBF(0.7) + K.WhiteKernel(1e-2), optimizer=None)
    return SIMEXRegressor(est, input_noise=0.1, n_replicates=2, random_state=0)


def _dask_codes():
    import dask.array as da

    return da.from_array(_codes(), chunks=(10, -1))


def _save(cls_name):
    import os
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        path = os.path.join(d, "index.npz")
        _index(cls_name).save(path)
        return os.path.getsize(path)


# ============================================================================ the tests
SPECS = _specs()
SPEC_BY_NAME = {s.name: s for s in SPECS}


def _module_of(spec: Spec) -> str:
    return spec.name.split(".", 1)[0]


def _params(spec_name: str, variant: Variant):
    spec = SPEC_BY_NAME[spec_name]
    marks = []
    branch = spec.xfail.get(variant.id) or spec.xfail.get("*")
    if branch is None:
        branch = XFAIL.get(f"{spec_name}({variant.id})")
    if branch is not None:
        marks.append(pytest.mark.xfail(strict=True, reason=f"fixed on branch {branch}"))
    return pytest.param(spec_name, variant, id=f"{spec_name}({variant.id})", marks=marks)


#: Failing cases of other branches' families: ``"spec(arg:variant)" -> branch``.
XFAIL: dict[str, str] = {
    case: branch for branch, cases in XFAIL_BY_BRANCH.items() for case in cases
}


def _public_callables() -> list[str]:
    """Every public callable the battery must cover, by the names the table uses."""
    names = []
    for mod_name in MODULES:
        try:
            mod = importlib.import_module(f"npml.{mod_name}")
        except ImportError:
            continue
        for name in mod.__all__:
            obj = getattr(mod, name)
            if isinstance(obj, type):
                estimator = issubclass(obj, BaseEstimator)
                if not estimator:
                    names.append(f"{mod_name}.{name}")
                for klass in obj.__mro__:
                    if not klass.__module__.startswith("npml"):
                        continue
                    for meth, fn in vars(klass).items():
                        if not callable(fn) or isinstance(fn, staticmethod | classmethod | type):
                            continue
                        if (meth.startswith("_") and meth != "__call__") or (
                            estimator and meth in SKLEARN_API
                        ):
                            continue
                        # an inherited method is covered by its defining class's case
                        # (by the exported class's where the defining class is private)
                        family = klass.__module__.split(".")[1]
                        owner = name if klass.__name__.startswith("_") else klass.__name__
                        names.append(f"{family}.{owner}.{meth}")
            elif callable(obj):
                names.append(f"{mod_name}.{name}")
    return sorted(set(names))


def _covered(name: str) -> bool:
    base = name
    return any(s.name == base or s.name.startswith(base + "[") for s in SPECS)


def test_every_public_callable_has_a_case():
    missing = [n for n in _public_callables() if not _covered(n)]
    assert not missing, f"public callables without a bad-input case: {missing}"


@pytest.mark.parametrize("spec_name", sorted(SPEC_BY_NAME))
def test_case_names_every_parameter(spec_name):
    # the case table follows each signature: every parameter has a kind (or a reason)
    spec = SPEC_BY_NAME[spec_name]
    params = signature_parameters(spec.target)
    if not params and spec.target.__doc__:
        params = _docstring_parameters(spec.target)
    assert set(spec.args) == set(params), (
        f"{spec_name}: case arguments {sorted(spec.args)} != signature {sorted(params)}"
    )


def _docstring_parameters(target) -> list[str]:
    # for (*args, **kwargs) wrappers: the numpydoc "Parameters" section
    doc = inspect.getdoc(target) or ""
    if "Parameters" not in doc:
        return []
    section = doc.split("Parameters", 1)[1].split("\n\n", 1)[0].splitlines()[2:]
    names = []
    for line in section:
        if line and not line.startswith(" ") and ":" in line:
            names.extend(n.strip() for n in line.split(":", 1)[0].split(","))
    return names


@pytest.mark.parametrize("spec_name", sorted(SPEC_BY_NAME))
def test_valid_baseline_runs_and_is_finite(spec_name):
    # the baseline must be valid, or every refusal below would prove nothing
    spec = SPEC_BY_NAME[spec_name]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        out = spec.run(**spec.baseline())
    assert_finite_output(out, spec_name)


CASES = [_params(s.name, v) for s in SPECS for v in variants(s)]


def test_xfail_marks_name_existing_cases_of_other_branches_only():
    # a stale id (a renamed case) or a mark on a family this branch fixes is a mistake
    ids = {f"{s.name}({v.id})" for s in SPECS for v in variants(s)}
    stale = sorted(set(XFAIL) - ids)
    assert not stale, f"xfail ids without a case: {stale[:10]}"
    for case, branch in XFAIL.items():
        assert OWNER.get(case.split(".", 1)[0]) == branch, case


@pytest.mark.parametrize(("spec_name", "variant"), CASES)
def test_bad_input(spec_name, variant):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        check_variant(SPEC_BY_NAME[spec_name], variant)


# ============================================================================ atomic fits
class _FailingRegressor(GaussianProcessRegressor):
    """A forward model whose fit fails after the caller has prepared its scalers."""

    def fit(self, X, y):
        raise RuntimeError("simulated failure inside the forward model's fit")


def _snapshot(model):
    return {k: (v.copy() if isinstance(v, np.ndarray) else v) for k, v in vars(model).items()}


def _assert_same_state(before: dict, model) -> None:
    after = vars(model)
    assert set(after) == set(before)
    for key, value in before.items():
        if isinstance(value, np.ndarray):
            np.testing.assert_array_equal(after[key], value, err_msg=key)
        else:
            assert after[key] is value, key


@pytest.mark.parametrize(
    "bad",
    [
        {"X": "nan"},
        {"X": "scale"},
        {"y": "wide"},
        {"y": "rows"},
        {"y": "text"},
    ],
    ids=lambda b: next(iter(b.items()))[0] + ":" + next(iter(b.values())),
)
@pytest.mark.parametrize("method", ["fit", "partial_fit"])
def test_forward_model_ik_failed_fit_changes_nothing(method, bad):
    from npml.gaussian_process import SparseOnlineGPRegressor
    from npml.robotics import ForwardModelIK

    b = _wam_data()
    X, Q = b.target[:40] / 1000.0, b.data[:40]
    model = ForwardModelIK(SparseOnlineGPRegressor(K.RBF(0.7), capacity=20), max_search_iter=10)
    model.fit(X[:30], Q[:30])
    before, pred = _snapshot(model), model.predict(X[30:33])
    Xb, Qb = X[30:].copy(), Q[30:].copy()
    if bad.get("X") == "nan":
        Xb[2, 1] = np.nan
    elif bad.get("X") == "scale":
        Xb *= 1e300  # the scalers of this batch would differ from the fitted ones
    elif bad.get("y") == "wide":
        if method == "fit":
            pytest.skip("a refit may change the number of joints")
        Qb = np.hstack([Qb, Qb])  # partial_fit: other joints than the fitted model's
    elif bad.get("y") == "text":
        Qb = np.full(Qb.shape, "a")
    else:
        Qb = Qb[:-1]
    with pytest.raises(ValueError):
        getattr(model, method)(Xb, Qb)
    _assert_same_state(before, model)
    np.testing.assert_array_equal(model.predict(X[30:33]), pred)


def test_forward_model_ik_fit_failing_inside_the_regressor_changes_nothing():
    from npml.robotics import ForwardModelIK

    b = _wam_data()
    X, Q = b.target[:40] / 1000.0, b.data[:40]
    model = ForwardModelIK(max_search_iter=10).fit(X[:30], Q[:30])
    before, pred = _snapshot(model), model.predict(X[30:33])
    model.set_params(regressor=_FailingRegressor())
    before["regressor"] = model.regressor
    with pytest.raises(RuntimeError, match="simulated failure"):
        model.fit(X * 3.0 + 1.0, Q)  # other scalers: a half-done fit would move predictions
    _assert_same_state(before, model)
    np.testing.assert_array_equal(model.predict(X[30:33]), pred)


# ============================================================================ issue examples
@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda: _ss().knn_graph(X2, 3, weights="rfb"), r"weights='rfb'.*Did you mean 'rbf'"),
        (lambda: _ss().knn_graph(X2, 0), r"n_neighbors must be an integer in \[1"),
        (lambda: _ss().class_similarity(X2, Y1 > 0, [False, True], kind="x"), "kind='x'"),
        (
            lambda: _ss().graph_laplacian(np.array([[0.0, np.nan], [np.nan, 0.0]])),
            "W contains NaN",
        ),
        (
            lambda: _inn().extrapolate([0.0, 1.0, 2.0], [1.0, 2.0, 3.5], kind="quadratc"),
            "Did you mean 'quadratic'",
        ),
        (
            lambda: _rb().DHArm(np.where(np.eye(7, 3) > 0, np.nan, 0.1), np.ones((7, 2))),
            "dh contains NaN",
        ),
    ],
    ids=[
        "knn_graph-rfb",
        "knn_graph-k0",
        "class_similarity-x",
        "laplacian-nan",
        "quadratc",
        "dh-nan",
    ],
)
def test_the_issues_examples_are_refused_naming_the_argument(call, message):
    with pytest.raises(ValueError, match=message):
        call()


def _ss():
    import npml.semi_supervised as ss

    return ss


def _inn():
    import npml.input_noise as inn

    return inn


def _rb():
    import npml.robotics as rb

    return rb
