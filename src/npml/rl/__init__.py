"""GP- and kernel-based approximate reinforcement learning (report §2), on any gymnasium task.

Data: :func:`collect_rollouts` runs a policy in a gymnasium environment (or a vectorised
one) into :class:`Transitions`, the container every learner here reads.

Policies with analytic score functions and one flat parameter vector:
:class:`LinearGaussianPolicy` (linear in :class:`RBFFeatures` or the state),
:class:`RBFNetworkPolicy`, :class:`SoftmaxPolicy` (discrete actions).

Policy search (§2.2): :class:`GPPolicyGradient` — Monte-Carlo (eq. 3), GP action values
(eq. 4), cross-fitted GP baselines, the all-action gradient and Bayesian quadrature (npml's
extensions), the GP-variance exploration of eq. (1); :class:`GibbsExplorationPolicy`
(eq. 2); :class:`PolicyGradientLearner`, the loop that learns on an environment.

Value learning (§2.5): :class:`KernelLSTD` (ALD sparsification and the one-pass updates of
eqs. 10-11, optional Laplacian admission/replacement on a k-NN or eSIG graph),
:class:`KernelRLSTD` (the bounded one-pass alternative: recursive LSTD in the ALD
coordinates of the dictionary), :func:`batch_lstd`.

Manifold kernels (§2.3): :class:`ShortestPathGPRegressor` (batch) and
:class:`OnlineShortestPathGraph` (the ε-graph grown on line with temporal edges, both
new-point rules of the report); :class:`KernelBasedQIteration` (fitted Q-iteration with an
averaging kernel: converges for any data) and :class:`LeastSquaresPolicyIteration` learn
control on such features.

Oracle: :class:`LinearQuadraticTask`, whose values, returns, action values and gradients
are known in closed form.
"""

from ._data import Transitions, collect_rollouts, returns_to_go
from ._klstd import KernelLSTD, KernelRLSTD, batch_lstd
from ._learner import PolicyGradientLearner
from ._lqr import LinearQuadraticTask
from ._lspi import KernelBasedQIteration, LeastSquaresPolicyIteration
from ._manifold import OnlineShortestPathGraph, ShortestPathGPRegressor
from ._policies import LinearGaussianPolicy, RBFFeatures, RBFNetworkPolicy, SoftmaxPolicy
from ._policy_gradient import GibbsExplorationPolicy, GPPolicyGradient
from ._proximity import proximity_graph

__all__ = [
    "GPPolicyGradient",
    "GibbsExplorationPolicy",
    "KernelBasedQIteration",
    "KernelLSTD",
    "KernelRLSTD",
    "LeastSquaresPolicyIteration",
    "LinearGaussianPolicy",
    "LinearQuadraticTask",
    "OnlineShortestPathGraph",
    "PolicyGradientLearner",
    "RBFFeatures",
    "RBFNetworkPolicy",
    "ShortestPathGPRegressor",
    "SoftmaxPolicy",
    "Transitions",
    "batch_lstd",
    "collect_rollouts",
    "proximity_graph",
    "returns_to_go",
]
