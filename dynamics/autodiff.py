"""Exact derivatives of the small vector-valued functions that describe a mechanical system.

Two tools, both exact to rounding error (no finite-difference step to tune):

* :func:`complex_step_jacobian` for first derivatives of functions written with numpy
  (``f(q + i h e_k)`` with ``h = 1e-30``). The generic engine uses it for dG/dq and dΩ/dq.
* :class:`Dual`, forward-mode dual numbers that nest, for derivatives of derivatives: the Lie
  brackets [X, [Y, Z]] of chapter 5 need Jacobians of Jacobians. ``np.sin`` and friends act on
  object arrays of duals by calling the element's ``sin`` method, so the vehicles' vector fields
  work unchanged.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

_COMPLEX_STEP = 1e-30
_tags = itertools.count(1)


def complex_step_jacobian(f: Callable[[NDArray], NDArray], q: NDArray) -> NDArray:
    """Return J with ``J[..., k] = d f(q) / d q_k`` by the complex-step method.

    ``f`` must be complex-analytic in ``q`` (no ``abs``, no comparisons on ``q``).
    """
    q = np.asarray(q, dtype=float)
    columns = []
    for k in range(q.shape[0]):
        qc = q.astype(complex)
        qc[k] += 1j * _COMPLEX_STEP
        columns.append(np.imag(np.asarray(f(qc))) / _COMPLEX_STEP)
    return np.stack(columns, axis=-1)


class Dual:
    """A number ``value + eps·ε`` with ε² = 0, tagged so that nested derivatives do not mix.

    A dual with a larger tag was made later, by an inner derivative; it is the outer structure
    of any operation with an older dual, which it treats as a constant.
    """

    __slots__ = ("eps", "tag", "value")

    def __init__(self, value, eps, tag: int):
        self.value = value
        self.eps = eps
        self.tag = tag

    def _split(self, other):
        """Value and ε-part of ``other`` as seen from ``self``'s tag."""
        if isinstance(other, Dual) and other.tag == self.tag:
            return other.value, other.eps
        return other, 0.0

    def _lead(self, other) -> bool:
        """True when ``self`` is the outer structure of an operation with ``other``."""
        return not (isinstance(other, Dual) and other.tag > self.tag)

    def __add__(self, other):
        if not self._lead(other):
            return other.__radd__(self)
        v, e = self._split(other)
        return Dual(self.value + v, self.eps + e, self.tag)

    def __radd__(self, other):
        return Dual(other + self.value, self.eps, self.tag)

    def __sub__(self, other):
        if not self._lead(other):
            return other.__rsub__(self)
        v, e = self._split(other)
        return Dual(self.value - v, self.eps - e, self.tag)

    def __rsub__(self, other):
        return Dual(other - self.value, -self.eps, self.tag)

    def __mul__(self, other):
        if not self._lead(other):
            return other.__rmul__(self)
        v, e = self._split(other)
        return Dual(self.value * v, self.eps * v + self.value * e, self.tag)

    def __rmul__(self, other):
        return Dual(other * self.value, other * self.eps, self.tag)

    def __truediv__(self, other):
        if not self._lead(other):
            return other.__rtruediv__(self)
        v, e = self._split(other)
        return Dual(self.value / v, (self.eps * v - self.value * e) / (v * v), self.tag)

    def __rtruediv__(self, other):
        return Dual(other / self.value, -other * self.eps / (self.value * self.value), self.tag)

    def __pow__(self, p):
        if isinstance(p, Dual):
            raise TypeError("Dual ** Dual is not supported; use exp(p * log(x))")
        return Dual(self.value**p, p * self.value ** (p - 1) * self.eps, self.tag)

    def __neg__(self):
        return Dual(-self.value, -self.eps, self.tag)

    def __pos__(self):
        return self

    # numpy calls these on object arrays: np.sin(array_of_duals) -> element.sin()
    def sin(self):
        return Dual(_call("sin", self.value), _call("cos", self.value) * self.eps, self.tag)

    def cos(self):
        return Dual(_call("cos", self.value), -_call("sin", self.value) * self.eps, self.tag)

    def exp(self):
        ev = _call("exp", self.value)
        return Dual(ev, ev * self.eps, self.tag)

    def log(self):
        return Dual(_call("log", self.value), self.eps / self.value, self.tag)

    def sqrt(self):
        s = _call("sqrt", self.value)
        return Dual(s, self.eps / (2 * s), self.tag)

    def tan(self):
        t = _call("tan", self.value)
        return Dual(t, (1 + t * t) * self.eps, self.tag)

    def arctan(self):
        return Dual(_call("arctan", self.value), self.eps / (1 + self.value * self.value), self.tag)

    def __repr__(self) -> str:
        return f"Dual({self.value!r}, {self.eps!r}, tag={self.tag})"


def _call(name: str, x):
    """Apply an elementary function to a float or to a (nested) dual."""
    if isinstance(x, Dual):
        return getattr(x, name)()
    return getattr(math, "atan" if name == "arctan" else name)(x)


def _eps_part(x, tag: int):
    return x.eps if isinstance(x, Dual) and x.tag == tag else 0.0


def dual_jacobian(f: Callable[[NDArray], NDArray], q) -> NDArray:
    """Return J with ``J[i, k] = d f_i / d q_k`` by forward-mode dual numbers.

    ``q`` may itself hold duals (from an enclosing derivative): the result then holds duals
    too, which is what makes nested derivatives exact.
    """
    q = np.asarray(q, dtype=object)
    n = q.shape[0]
    columns = []
    for k in range(n):
        tag = next(_tags)
        qd = np.array([Dual(q[i], 1.0 if i == k else 0.0, tag) for i in range(n)], dtype=object)
        out = np.asarray(f(qd), dtype=object).ravel()
        columns.append([_eps_part(v, tag) for v in out])
    return np.array(columns, dtype=object).T


def as_float(a) -> NDArray:
    """Convert an object array of plain numbers into a float array."""
    return np.asarray(a, dtype=object).astype(float)
