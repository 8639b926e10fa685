"""Lie brackets and the Lie algebra rank condition (report sections 2.3 and 5.2).

The bracket uses the standard convention [X, Y] = (DY) X − (DX) Y, which is the negative of
the report's (ERRATA item 8); ranks do not depend on the sign. Derivatives are exact (nested
dual numbers, :mod:`dynamics.autodiff`), so brackets of any depth are exact to rounding.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from dynamics.autodiff import as_float, dual_jacobian

VectorField = Callable[[NDArray], NDArray]


def lie_bracket(X: VectorField, Y: VectorField) -> VectorField:
    """Return the vector field [X, Y] = (DY) X − (DX) Y."""

    def bracket(q):
        q = np.asarray(q, dtype=object)
        return dual_jacobian(Y, q) @ np.asarray(X(q), dtype=object) - dual_jacobian(
            X, q
        ) @ np.asarray(Y(q), dtype=object)

    return bracket


def evaluate(X: VectorField, q: NDArray) -> NDArray:
    """Evaluate a vector field at a float configuration, as a float vector."""
    return as_float(np.asarray(X(np.asarray(q, dtype=object)), dtype=object))


@dataclass(frozen=True)
class Bracket:
    """A named iterated bracket, for example ``[X2, [X1, X2]]``."""

    name: str
    field: VectorField
    depth: int


@dataclass(frozen=True)
class ConservedQuantity:
    """A function of q that no motion tangent to D can change.

    ``coefficients`` c give the exact one-form c·dq that annihilates the whole Lie algebra,
    so c·q is conserved (the coefficients were found to be the same at every sampled q).
    """

    coefficients: NDArray
    coordinates: tuple[str, ...]

    def __call__(self, q: NDArray) -> NDArray:
        return np.asarray(q) @ self.coefficients

    def __str__(self) -> str:
        terms = []
        for c, name in zip(self.coefficients, self.coordinates, strict=True):
            if abs(c) < 1e-12:
                continue
            sign = "-" if c < 0 else "+"
            mag = "" if abs(abs(c) - 1) < 1e-12 else f"{abs(c):.6g}*"
            terms.append(f"{sign} {mag}{name}")
        text = " ".join(terms)
        return text[2:] if text.startswith("+ ") else "-" + text[2:]


@dataclass(frozen=True)
class ControllabilityReport:
    """Outcome of the Lie algebra rank condition check."""

    dimension: int
    rank: int
    spanning: tuple[Bracket, ...]
    """Brackets that, together, reach the rank (in the order they were found)."""
    samples: NDArray
    """The configurations at which the rank was computed (one per row)."""
    conserved: tuple[ConservedQuantity, ...] = field(default=())
    unresolved_deficiency: int = 0
    """Annihilating one-forms whose coefficients vary with q (not reported as a c·q)."""

    @property
    def controllable(self) -> bool:
        return self.rank == self.dimension

    def verdict(self) -> str:
        if self.controllable:
            return (
                f"rank {self.rank} = dim Q: the Lie algebra rank condition holds; "
                "the system is (small-time locally) controllable"
            )
        text = (
            f"rank {self.rank} < dim Q = {self.dimension}: not controllable on Q; motions stay "
            f"on {self.rank}-dimensional leaves"
        )
        if self.conserved:
            text += " (level sets of " + ", ".join(str(c) for c in self.conserved) + ")"
        return text


def _rank(vectors: NDArray, tol: float) -> int:
    if len(vectors) == 0:
        return 0
    s = np.linalg.svd(np.atleast_2d(vectors), compute_uv=False)
    return int(np.sum(s > tol * max(1.0, s[0])))


def controllability(
    fields: Mapping[str, VectorField],
    coordinates: Sequence[str],
    *,
    max_depth: int = 4,
    samples: int = 4,
    seed: int = 0,
    tol: float = 1e-9,
) -> ControllabilityReport:
    """Check the Lie algebra rank condition for the distribution spanned by ``fields``.

    Brackets are generated level by level ([X_i, B] for every generator X_i and every bracket B
    of the level before) and kept when they raise the rank of the span at every one of several
    random configurations. When the final rank r is below n, the n − r one-forms that
    annihilate the span are computed at each sample; when they agree at all samples they are
    exact, and the linear function they define is reported as a conserved quantity.
    """
    n = len(coordinates)
    rng = np.random.default_rng(seed)
    Q = rng.uniform(-np.pi, np.pi, size=(samples, n))

    generators = [Bracket(name, X, 1) for name, X in fields.items()]
    kept: list[Bracket] = []
    values: list[NDArray] = []  # per kept bracket: (samples, n)

    def try_add(b: Bracket) -> bool:
        v = np.array([evaluate(b.field, q) for q in Q])
        new = [*values, v]
        ranks = [_rank(np.array([w[s] for w in new]), tol) for s in range(samples)]
        old = [_rank(np.array([w[s] for w in values]), tol) for s in range(samples)]
        if all(r > o for r, o in zip(ranks, old, strict=True)):
            kept.append(b)
            values.append(v)
            return True
        return False

    level = [b for b in generators if try_add(b)]
    depth = 1
    while len(kept) < n and depth < max_depth and level:
        depth += 1
        next_level = []
        for X in generators:
            for B in level:
                if X.name == B.name:
                    continue
                cand = Bracket(f"[{X.name}, {B.name}]", lie_bracket(X.field, B.field), depth)
                if try_add(cand):
                    next_level.append(cand)
                if len(kept) == n:
                    break
        level = next_level

    rank = len(kept)
    conserved: list[ConservedQuantity] = []
    unresolved = 0
    if rank < n:
        # Annihilator of the span at each sample, in a canonical (reduced row echelon) form.
        forms = []
        for s in range(samples):
            A = np.array([w[s] for w in values])
            _, _, Vt = np.linalg.svd(A)
            forms.append(_canonical_rows(Vt[rank:]))
        if all(np.allclose(f, forms[0], atol=1e-9) for f in forms[1:]):
            conserved = [ConservedQuantity(row, tuple(coordinates)) for row in forms[0]]
        else:
            unresolved = n - rank
    return ControllabilityReport(n, rank, tuple(kept), Q, tuple(conserved), unresolved)


def _canonical_rows(rows: NDArray) -> NDArray:
    """Reduced row echelon form of a basis, so that equal subspaces give equal matrices."""
    R = np.array(rows, dtype=float)
    r, c = 0, 0
    while r < R.shape[0] and c < R.shape[1]:
        p = r + int(np.argmax(np.abs(R[r:, c])))
        if abs(R[p, c]) < 1e-10:
            c += 1
            continue
        R[[r, p]] = R[[p, r]]
        R[r] /= R[r, c]
        for i in range(R.shape[0]):
            if i != r:
                R[i] -= R[i, c] * R[r]
        r += 1
        c += 1
    R[np.abs(R) < 1e-13] = 0.0
    return R
