"""A scikit-learn kernel parsed once into a description that every npml kernel routine reads.

scikit-learn's kernel objects (:mod:`sklearn.gaussian_process.kernels`) are npml's kernel
language.  npml needs more of a kernel than scikit-learn gives (input derivatives, a fast
one-point evaluation, a compiled loop), and all of that used to switch over kernel types
separately.  :func:`describe_kernel` walks a kernel tree once and returns a
:class:`KernelDescription`: its kind, amplitude (constant factors folded in), length scales,
extra parameter and operands.  The derivative code, the numpy closures and the compiled
loop's :class:`CompiledSpec` are all computed from it, and the radial profiles are indexed by
one table, :data:`RADIAL_CODES`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from sklearn.gaussian_process import kernels as K

__all__ = [
    "RADIAL_CODES",
    "CompiledSpec",
    "KernelDescription",
    "compiled_spec",
    "describe_kernel",
]

#: The one table of radial-profile codes (numpy profiles, compiled profiles and specs).
#: A radial kernel is ``amplitude * profile(r^2)`` with ``r^2 = sum_a (x_a - y_a)^2 / l_a^2``.
RADIAL_CODES: dict[str, int] = {"rbf": 0, "matern12": 1, "matern32": 2, "matern52": 3, "rq": 4}

_MATERN_KINDS = {0.5: "matern12", 1.5: "matern32", 2.5: "matern52"}

#: Kinds whose input derivatives npml implements.
_DIFFERENTIABLE = {*RADIAL_CODES, "constant", "white", "dot", "sum", "product", "power"}


@dataclass(frozen=True, eq=False)
class KernelDescription:
    """What npml knows about a kernel: ``amplitude * base(x, y)``.

    Attributes
    ----------
    kind : str
        A radial profile (a key of :data:`RADIAL_CODES`), ``"constant"`` (base 1),
        ``"white"`` (base ``[x is y]``, zero between distinct point sets), ``"dot"``
        (``extra**2 + x . y``), ``"sum"``, ``"product"``, ``"power"`` (``parts[0] ** extra``),
        or ``"other"`` (a kernel npml only evaluates through scikit-learn).
    kernel : sklearn.gaussian_process.kernels.Kernel
        The kernel this node describes.
    amplitude : float
        Constant factor (products with a ``ConstantKernel`` are folded into it).
    length_scale : ndarray of shape (n_features,) or (1,), or None
        Length scales of a radial kind (one entry for an isotropic kernel).
    extra : float
        The rational-quadratic ``alpha``, the ``DotProduct`` ``sigma_0``, or an exponent.
    parts : tuple of KernelDescription
        Operands of a sum, product or power.
    reason : str
        For ``kind == "other"``: why npml cannot differentiate or compile it.
    """

    kind: str
    kernel: K.Kernel
    amplitude: float = 1.0
    length_scale: np.ndarray | None = None
    extra: float = 0.0
    parts: tuple[KernelDescription, ...] = field(default=())
    reason: str = ""

    @property
    def code(self) -> int:
        """Radial-profile code, or -1 for a non-radial kind."""
        return RADIAL_CODES.get(self.kind, -1)

    @property
    def is_radial(self) -> bool:
        return self.kind in RADIAL_CODES

    @property
    def differentiable(self) -> bool:
        """Whether :func:`~npml.kernels.kernel_derivatives` supports the whole tree."""
        return self.kind in _DIFFERENTIABLE and all(p.differentiable for p in self.parts)

    def first_unsupported(self) -> KernelDescription | None:
        """The first node (depth first) that npml cannot differentiate, or None."""
        if self.kind not in _DIFFERENTIABLE:
            return self
        for p in self.parts:
            bad = p.first_unsupported()
            if bad is not None:
                return bad
        return None

    def scaled(self, factor: float) -> KernelDescription:
        return KernelDescription(
            self.kind,
            self.kernel,
            self.amplitude * factor,
            self.length_scale,
            self.extra,
            self.parts,
            self.reason,
        )


def describe_kernel(kernel: K.Kernel) -> KernelDescription:
    """Parse a scikit-learn kernel into a :class:`KernelDescription`.

    Parameters
    ----------
    kernel : sklearn.gaussian_process.kernels.Kernel

    Returns
    -------
    KernelDescription

    Examples
    --------
    >>> from sklearn.gaussian_process.kernels import ConstantKernel, RBF
    >>> d = describe_kernel(ConstantKernel(2.0) * RBF([1.0, 0.5]))
    >>> d.kind, d.amplitude, d.length_scale.tolist()
    ('rbf', 2.0, [1.0, 0.5])
    """
    kind = type(kernel)
    if kind is K.RBF:
        return _radial("rbf", kernel)
    if kind is K.Matern:
        nu = float(kernel.nu)
        if np.isinf(nu):
            return _radial("rbf", kernel)
        if nu in _MATERN_KINDS:
            return _radial(_MATERN_KINDS[nu], kernel)
        return KernelDescription(
            "other",
            kernel,
            reason=f"Matern needs nu in (0.5, 1.5, 2.5, inf) for input derivatives; got "
            f"nu={nu}. Other orders need Bessel-function derivatives that npml does not "
            "implement.",
        )
    if kind is K.RationalQuadratic:
        return _radial("rq", kernel, extra=float(kernel.alpha))
    if kind is K.ConstantKernel:
        return KernelDescription("constant", kernel, amplitude=float(kernel.constant_value))
    if kind is K.WhiteKernel:
        return KernelDescription("white", kernel, amplitude=float(kernel.noise_level))
    if kind is K.DotProduct:
        return KernelDescription("dot", kernel, extra=float(kernel.sigma_0))
    if kind in (K.Sum, K.Product):
        d1, d2 = describe_kernel(kernel.k1), describe_kernel(kernel.k2)
        if kind is K.Product:
            # Fold constant factors into the amplitude of the other operand (not into a
            # kernel npml only evaluates through scikit-learn: that one keeps its object).
            if d1.kind == "constant" and d2.kind != "other":
                return _refer(d2.scaled(d1.amplitude), kernel)
            if d2.kind == "constant" and d1.kind != "other":
                return _refer(d1.scaled(d2.amplitude), kernel)
        return KernelDescription("sum" if kind is K.Sum else "product", kernel, parts=(d1, d2))
    if kind is K.Exponentiation:
        return KernelDescription(
            "power",
            kernel,
            extra=float(kernel.exponent),
            parts=(describe_kernel(kernel.kernel),),
        )
    return KernelDescription("other", kernel, reason=f"type {kind.__name__}")


def _radial(kind: str, kernel: K.Kernel, extra: float = 0.0) -> KernelDescription:
    ls = np.atleast_1d(np.asarray(kernel.length_scale, dtype=float)).copy()
    return KernelDescription(kind, kernel, length_scale=ls, extra=extra)


def _refer(desc: KernelDescription, kernel: K.Kernel) -> KernelDescription:
    """``desc`` re-labelled as describing ``kernel`` (a product folded into an amplitude)."""
    return KernelDescription(
        desc.kind, kernel, desc.amplitude, desc.length_scale, desc.extra, desc.parts, desc.reason
    )


@dataclass(frozen=True)
class CompiledSpec:
    """What the compiled on-line GP loop needs of a radial kernel.

    Attributes
    ----------
    code : int
        Radial-profile code (:data:`RADIAL_CODES`).
    amplitude : float
    inv_l2 : ndarray of shape (n_features,)
        ``1 / length_scale**2`` per feature.
    extra : float
        Rational-quadratic ``alpha`` (unused otherwise).
    """

    code: int
    amplitude: float
    inv_l2: np.ndarray
    extra: float


def compiled_spec(kernel: K.Kernel | KernelDescription, n_features: int) -> CompiledSpec | None:
    """The :class:`CompiledSpec` of a radial kernel (times a constant), else None."""
    desc = kernel if isinstance(kernel, KernelDescription) else describe_kernel(kernel)
    if not desc.is_radial:
        return None
    if desc.length_scale.size not in (1, n_features):
        raise ValueError(
            f"kernel {desc.kernel!r} has {desc.length_scale.size} length scales but the data "
            f"have {n_features} features; give one length scale or one per feature."
        )
    ls = np.broadcast_to(desc.length_scale, (n_features,))
    return CompiledSpec(desc.code, desc.amplitude, np.ascontiguousarray(1.0 / ls**2), desc.extra)
