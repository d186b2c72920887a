"""Generic bad-input generators for the battery in ``tests/test_bad_inputs.py``.

A callable's case (:class:`Spec`) lists every parameter of its signature with a *kind*
(:class:`Arr`, :class:`Opt`, :class:`Int`, :class:`Real`, :class:`Bools`, :class:`Fixed`) and a
valid baseline value.  :func:`variants` turns each kind into bad values, in the spirit of
scikit-learn's estimator checks: NaN and inf, wrong ndim and shape, empty arrays, strings and
string arrays where numbers are expected, misspelt options, out-of-range numbers, huge sizes
that must not allocate eagerly, and overflow-scale data (about 1e300) that must give finite
results or a clear error.
"""

from __future__ import annotations

import inspect
import re
import tracemalloc
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np

#: Overflow scale: squares and sums of squares overflow float64 (2**996 is about 6.7e299).
BIG = 2.0**996

#: Peak Python/numpy allocation allowed for a call with a huge size argument.
MAX_ALLOC_BYTES = 512 * 2**20


@dataclass(frozen=True)
class Arr:
    """An array argument; ``value`` is a valid baseline.

    ``ndim`` are the accepted numbers of dimensions (default: the baseline's), ``fixed_axes``
    the axes whose length is prescribed (one element fewer must be refused), ``rows`` whether
    the first axis must match another argument's, ``data`` whether overflow-scale values apply,
    ``empty`` whether an empty array must be refused, ``numeric`` whether NaN/inf/strings apply.
    """

    value: Any
    ndim: tuple[int, ...] | None = None
    fixed_axes: tuple[int, ...] = ()
    rows: bool = False
    data: bool = True
    empty: bool = True
    numeric: bool = True
    nan: bool = True


@dataclass(frozen=True)
class Opt:
    """A string option among ``options``."""

    value: str
    options: tuple[str, ...]


@dataclass(frozen=True)
class Int:
    """An integer in ``[low, high]``; ``huge`` a large valid-looking size that must not
    allocate eagerly (the call may succeed or refuse it)."""

    value: int
    low: int | None = None
    high: int | None = None
    huge: int | None = None


@dataclass(frozen=True)
class Real:
    """A finite real in the interval; ``huge`` whether 1e300 must give finite output or a
    clear error."""

    value: float
    low: float | None = None
    high: float | None = None
    include_low: bool = True
    include_high: bool = True
    huge: bool = False


@dataclass(frozen=True)
class Bools:
    """A boolean array (bools or 0/1)."""

    value: Any
    length: bool = True


@dataclass(frozen=True)
class Fixed:
    """Passed as is, never varied (models, kernels, callables, random states); ``why`` says
    why there is no bad-value generator for it."""

    value: Any
    why: str = "an object argument"


@dataclass
class Spec:
    """The case of one public callable.

    ``target`` is the public function, class or method whose signature the case covers;
    ``call(**kwargs)`` runs it (building any fitted model it needs) and returns its output;
    ``xfail`` maps variant ids (``"arg:variant"``) to the branch that fixes them;
    ``sklearn`` marks an estimator method that validates ``X`` with scikit-learn's
    ``validate_data``, whose messages are accepted as they are (scikit-learn's convention).
    """

    name: str
    target: Callable[..., Any]
    args: dict[str, Any]
    call: Callable[..., Any] | None = None
    xfail: dict[str, str] = field(default_factory=dict)
    sklearn: bool = False

    def run(self, **kwargs: Any) -> Any:
        fn = self.call if self.call is not None else self.target
        return fn(**kwargs)

    def baseline(self) -> dict[str, Any]:
        return {k: _copy(v.value) for k, v in self.args.items()}


def _copy(value: Any) -> Any:
    return value.copy() if isinstance(value, np.ndarray) else value


def signature_parameters(target: Callable[..., Any]) -> list[str]:
    """The parameters a case must cover: everything but ``self`` and ``*args``/``**kwargs``."""
    sig = inspect.signature(target)
    return [
        p.name
        for p in sig.parameters.values()
        if p.name != "self" and p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)
    ]


# ----------------------------------------------------------------------------- generators
@dataclass(frozen=True)
class Variant:
    """One bad input: ``arg`` replaced by ``value``; ``expect`` is ``"raises"`` (a
    ValueError/TypeError naming ``arg``), ``"finite"`` (finite output or such an error),
    ``"accept"`` (any output or such an error, never an internal error) or ``"no_alloc"``
    (like ``"accept"``, allocating less than :data:`MAX_ALLOC_BYTES`)."""

    arg: str
    kind: str
    value: Any
    expect: str = "raises"

    @property
    def id(self) -> str:
        return f"{self.arg}:{self.kind}"


def _as_array(value: Any) -> np.ndarray:
    return np.asarray(value)


def _array_variants(name: str, a: Arr) -> Iterator[Variant]:
    base = _as_array(a.value)
    ndims = a.ndim if a.ndim is not None else (base.ndim,)
    if a.numeric and base.dtype.kind in "fiu":
        flt = base.astype(float)
        if a.nan:
            for kind, bad in (("nan", np.nan), ("inf", np.inf), ("-inf", -np.inf)):
                v = flt.copy()
                v.flat[v.size // 2] = bad
                yield Variant(name, kind, v)
        yield Variant(name, "string", "abc")
        yield Variant(name, "string_array", np.full(base.shape, "abc"))
        yield Variant(name, "object_array", np.array([None] * max(base.size, 1), dtype=object))
        yield Variant(name, "bool_array", base.astype(bool), "accept")
        if a.data:
            yield Variant(name, "overflow_scale", flt * BIG, "finite")
            yield Variant(name, "underflow_scale", flt * 2.0**-1000, "finite")
    # wrong ndim: one more axis than the largest accepted, one fewer than the smallest
    up = base
    while up.ndim in ndims or up.ndim < max(ndims):
        up = up[np.newaxis]
    yield Variant(name, f"ndim{up.ndim}", up)
    if min(ndims) > 0:
        down = base
        while down.ndim >= min(ndims):
            down = down.reshape(-1)[0] if down.ndim == 1 else down.reshape(-1)
        yield Variant(name, f"ndim{np.ndim(down)}", down)
    for axis in a.fixed_axes:
        if base.ndim > axis and base.shape[axis] > 0:
            short = np.take(base, range(base.shape[axis] - 1), axis=axis)
            yield Variant(name, f"shape_axis{axis}", short)
    if a.rows and base.ndim >= 1 and base.shape[0] > 1:
        yield Variant(name, "rows_mismatch", base[:-1])
    if a.empty and base.ndim >= 1:
        yield Variant(name, "empty", base[:0])


def _misspell(value: str) -> str:
    if len(value) > 3:
        return value[:-2] + value[-1]  # "quadratic" -> "quadratc"
    return value + "x"


def variants(spec: Spec) -> Iterator[Variant]:
    """Every bad input of ``spec``, one argument at a time."""
    for name, a in spec.args.items():
        if isinstance(a, Arr):
            yield from _array_variants(name, a)
        elif isinstance(a, Opt):
            bad = _misspell(a.value)
            if bad not in a.options:
                yield Variant(name, "misspelt", bad)
            yield Variant(name, "unknown", "no-such-option")
            yield Variant(name, "not_a_string", 3)
        elif isinstance(a, Int):
            yield Variant(name, "float", a.value + 0.5)
            yield Variant(name, "string", str(a.value))
            if a.low is not None:
                yield Variant(name, "below_low", a.low - 1)
                if a.low - 1 > -1:
                    yield Variant(name, "negative", -1)
            if a.high is not None:
                yield Variant(name, "above_high", a.high + 1)
            if a.huge is not None:
                yield Variant(name, "huge", a.huge, "no_alloc")
        elif isinstance(a, Real):
            yield Variant(name, "nan", float("nan"))
            yield Variant(name, "inf", float("inf"))
            yield Variant(name, "string", str(a.value))
            if a.low is not None:
                below = a.low if not a.include_low else a.low - max(1.0, abs(a.low))
                yield Variant(name, "below_low", below)
            if a.high is not None:
                above = a.high if not a.include_high else a.high + max(1.0, abs(a.high))
                yield Variant(name, "above_high", above)
            if a.huge:
                yield Variant(name, "huge", 1e300, "finite")
        elif isinstance(a, Bools):
            base = np.asarray(a.value)
            yield Variant(name, "strings", np.where(base, "yes", "no"))
            yield Variant(name, "floats", np.where(base, 0.5, 0.0))
            yield Variant(name, "ndim2", base[np.newaxis])
            if a.length:
                yield Variant(name, "length", base[:-1])
        elif isinstance(a, Fixed):
            continue
        else:  # pragma: no cover - a mistake in the table
            raise TypeError(f"unknown argument kind for {spec.name}.{name}: {a!r}")


# ----------------------------------------------------------------------------- checks
def _floats(out: Any) -> Iterator[np.ndarray]:
    if isinstance(out, dict):
        for v in out.values():
            yield from _floats(v)
    elif isinstance(out, list | tuple):
        for v in out:
            yield from _floats(v)
    elif isinstance(out, np.ndarray | float | np.floating):
        arr = np.asarray(out)
        if arr.dtype.kind in "fc":
            yield arr
    elif hasattr(out, "toarray") and hasattr(out, "data"):  # a scipy sparse matrix
        yield np.asarray(out.data)


def assert_finite_output(out: Any, what: str) -> None:
    for arr in _floats(out):
        assert np.all(np.isfinite(arr)), f"{what}: non-finite output {arr.ravel()[:5]}"


def check_variant(spec: Spec, v: Variant) -> None:
    """Run ``spec`` with ``v`` and check the expectation (raises AssertionError if not)."""
    kwargs = spec.baseline()
    kwargs[v.arg] = v.value
    what = f"{spec.name}({v.arg}={v.kind})"
    if v.expect == "no_alloc":
        tracemalloc.start()
        try:
            out = _call_or_error(spec, kwargs, v, what)
            peak = tracemalloc.get_traced_memory()[1]
        finally:
            tracemalloc.stop()
        assert peak < MAX_ALLOC_BYTES, f"{what} allocated {peak / 2**20:.0f} MiB eagerly"
        return
    if v.expect == "raises":
        try:
            spec.run(**kwargs)
        except (ValueError, TypeError) as exc:
            _assert_names(exc, v, what, spec.sklearn)
            return
        raise AssertionError(f"{what} was accepted; expected a ValueError naming {v.arg!r}")
    out = _call_or_error(spec, kwargs, v, what)
    if v.expect == "finite" and out is not _REFUSED:
        assert_finite_output(out, what)


_REFUSED = object()


def _call_or_error(spec: Spec, kwargs: dict, v: Variant, what: str) -> Any:
    try:
        return spec.run(**kwargs)
    except (ValueError, TypeError) as exc:
        _assert_names(exc, v, what, spec.sklearn)
        return _REFUSED


#: scikit-learn's own validation messages (``check_array``/``validate_data``).
SKLEARN_MESSAGES = re.compile(
    r"Expected 2D array|Found array with|could not convert string to float|"
    r"dtype='numeric' is not compatible|Input (X )?contains|Complex data not supported|"
    r"features, but \w+ is expecting|Found input variables with inconsistent|"
    r"Input should have at least 1 dimension"
)


def _assert_names(exc: BaseException, v: Variant, what: str, sklearn: bool = False) -> None:
    msg = str(exc)
    if sklearn and v.arg in ("X", "y") and SKLEARN_MESSAGES.search(msg):
        return
    # the name as a word ("y" in "StrDType" does not count)
    assert re.search(rf"(?<![A-Za-z0-9_]){re.escape(v.arg)}(?![A-Za-z0-9_])", msg), (
        f"{what} raised {type(exc).__name__} not naming {v.arg!r}: {msg!r}"
    )
