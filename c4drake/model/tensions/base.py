"""The tension-method interface and registry: `TensionResult`, `TensionMethod`, `register`,
`get_method`, and the bound checks (`check_bounds`, `limits_text`) every method shares."""

from __future__ import annotations

import dataclasses
import inspect

import numpy as np

from c4drake.errors import InputError
from c4drake.validation import one_of, vector


STATUS_CODES = {"ok": 0, "negative": 1, "above_max": 2, "infeasible": 3}
#: The status names by code (the `allocation_status` output of the allocator system).
STATUS_NAMES = tuple(sorted(STATUS_CODES, key=STATUS_CODES.get))


@dataclasses.dataclass
class TensionResult:
    """A tension vector with its wrench residual ‖J T − w‖ and a status.

    status: "ok" (all tensions within the method's bounds and J T = w), "negative" (some tension
    below t_min or below zero), "above_max" (some tension above t_max) or "infeasible" (no tensions
    within the bounds balance w: `tensions` then give the closest wrench within the bounds).
    """

    tensions: np.ndarray
    residual: float
    status: str
    active_set: np.ndarray | None = None  # +1 at t_min, −1 at t_max, 0 free (`TensionQP`)

    @property
    def ok(self) -> bool:
        return self.status == "ok"


class NonSmoothAllocation(RuntimeError):
    """The QP's tensions are only piecewise smooth at this point (`ActiveSetStructure`), so a
    derivative on one active set is not the allocation's. `structure` says why."""

    def __init__(self, message, structure):
        super().__init__(message)
        self.structure = structure


@dataclasses.dataclass
class ActiveSetStructure:
    """The QP optimum's active set as sensitivity analysis sees it (`TensionQP.structure`).

    `side` (m): +1 at t_min, −1 at t_max, 0 strictly inside (to `rtol`); `rank`: the number of
    wrench directions the cables strictly inside span; `pieces`: the active sets (same coding)
    of the smooth pieces of the allocation that meet at this optimum — fixed-active-set maps
    (`kkt_tensions`) whose free cables span all six wrench directions and that pass through
    this optimum with bound multipliers ≥ 0. `smooth` when there is exactly one, the cables at
    their bounds being strongly active (multipliers > `rtol` × their scale) and those inside
    spanning the wrench space (LICQ and strict complementarity: then the allocation is
    differentiable and its derivative is that piece's).
    """

    side: np.ndarray
    rank: int
    pieces: list
    rtol: float

    @property
    def smooth(self) -> bool:
        return self.rank == 6 and len(self.pieces) == 1

    def describe(self, names=None) -> str:
        """Why the allocation is not smooth here, in one sentence ("" if it is)."""
        if self.smooth:
            return ""
        names = names or [str(k + 1) for k in range(len(self.side))]
        at_min, at_max = np.flatnonzero(self.side > 0), np.flatnonzero(self.side < 0)
        bounds = ", ".join(f"{len(ks)} at {label} ({' '.join(names[k] for k in ks)})"
                           for ks, label in ((at_min, "t_min"), (at_max, "t_max")) if len(ks))
        inside = int(np.count_nonzero(self.side == 0))
        if self.rank < 6:
            why = (f"the {inside} cables strictly inside their bounds span only {self.rank} of "
                   f"the 6 wrench directions ({bounds})")
        else:
            why = f"a bound's multiplier vanishes (to {self.rtol:g} of its scale; {bounds})"
        return (f"degenerate active set: {why}, so {len(self.pieces)} smooth pieces of the "
                "allocation meet here")


def _check(J, w):
    J = np.asarray(J, dtype=float)
    w = np.asarray(w, dtype=float).reshape(-1)
    if J.ndim != 2 or J.shape[0] != 6 or w.shape != (6,):
        raise InputError(f"J must be 6 × m and w 6-vector; got J {J.shape} and w {w.shape}")
    if not (np.all(np.isfinite(J)) and np.all(np.isfinite(w))):
        raise InputError("J and w must be finite (a NaN or inf reached the tension distribution)")
    return J, w


def _status(T, t_min=0.0, t_max=np.inf, tol=1e-9) -> str:
    """"negative" if some T_k < t_min − tol, else "above_max" if some T_k > t_max + tol, else
    "ok"."""
    return ("negative" if np.any(T < t_min - tol) else
            "above_max" if np.any(T > t_max + tol) else "ok")


def _result(J, w, T):
    return TensionResult(T, float(np.linalg.norm(J @ T - w)), _status(T))


def check_bounds(t_min, t_max, num_cables):
    """(t_min, t_max) as (m,) arrays from 1 or m values each: t_min finite and ≥ 0 (cables
    cannot push), t_max > t_min (inf for no upper limit). The package's one rule for tension
    limits: every function that takes them checks them here."""
    # a message shows an array as the list it holds
    t_min, t_max = (v.tolist() if isinstance(v, np.ndarray) else v for v in (t_min, t_max))
    lower = vector(t_min, "t_min", num_cables, "N; cables cannot push", minimum=0.0)
    try:
        upper = np.broadcast_to(np.asarray(t_max, dtype=float), (num_cables,)).copy()
    except (TypeError, ValueError):
        upper = np.full(num_cables, np.nan)
    if not np.all(upper > lower):
        raise InputError(f"t_max = {t_max!r}: must be 1 or {num_cables} numbers greater than "
                         f"t_min = {t_min!r} (N; inf for no upper limit)")
    return lower, upper


def limit_text(values) -> str:
    """A tension limit for a message: "100" for one value (or all equal), "100…300" for
    per-cable values, their lowest and highest (N)."""
    values = np.atleast_1d(np.asarray(values, dtype=float))
    low, high = values.min(), values.max()
    return f"{low:g}" if low == high else f"{low:g}…{high:g}"


def limits_text(t_min, t_max) -> str:
    """"[t_min, t_max] N" for a message, per-cable limits as ranges ("… N per cable")."""
    per_cable = np.ptp(np.atleast_1d(t_min)) > 0 or np.ptp(np.atleast_1d(t_max)) > 0
    return (f"[{limit_text(t_min)}, {limit_text(t_max)}] N"
            + (" per cable" if per_cable else ""))


def check_num_cables(num_cables) -> int:
    """`num_cables` as an int: at least six cables, one per wrench direction."""
    if isinstance(num_cables, bool) or not isinstance(num_cables, (int, np.integer)) or (
            num_cables < 6):
        raise InputError(f"num_cables = {num_cables!r}: must be an integer ≥ 6 (J is 6 × m)")
    return int(num_cables)


class TensionMethod:
    """The interface every tension-distribution method implements, for J T = w (eq. 3–4).

    - `name`: what `register` files it under, e.g. "qp";
    - the constructor `(t_min=0.0, t_max=10_000.0, num_cables=12, *, its options)`, every value
      checked (one `InputError` naming the field, the value and what is allowed);
    - `solve(J, w, warm_start=None) -> TensionResult`, its status judged against the method's
      bounds [t_min, t_max]; the third argument, the warm start (`TensionQP` calls it
      `active_set`), is the previous result's `active_set` (or `warm_start_from` the tensions
      held) and changes only the time taken;
    - `enforces_bounds`: True when `solve` keeps t_min ≤ T ≤ t_max and reports a wrench it
      cannot supply as "infeasible" (what `c4drake.model.allocation.Allocator`'s saturation is for);
    - `uses_bounds`: True when the tensions depend on [t_min, t_max] (the bounded methods, the
      closed form's midpoint);
    - for linearisation, `structure(J, tensions)` — None where the method is smooth wherever it
      is defined, else the optimum's `ActiveSetStructure` — and
      `differentiable_tensions(J, w, result)`: `result` re-evaluated for J and w of any scalar
      type (float or AutoDiffXd) on its active set.

    A new method is one subclass decorated with `register`.
    """

    name = ""
    enforces_bounds = False
    uses_bounds = False

    def __init__(self, t_min=0.0, t_max=10_000.0, num_cables=12):
        self.num_cables = check_num_cables(num_cables)
        self.t_min, self.t_max = check_bounds(t_min, t_max, self.num_cables)
        self._status_tol = 1e-9 * self.t_max.max(where=np.isfinite(self.t_max), initial=1.0)

    def solve(self, J, w, warm_start=None) -> TensionResult:
        raise NotImplementedError

    def differentiable_tensions(self, J, w, result):
        raise NotImplementedError(f"tension method {self.name!r} has no derivative")

    def structure(self, J, tensions) -> ActiveSetStructure | None:
        return None

    def warm_start_from(self, tensions):
        """The warm start for the next `solve` from the tensions of the last (a sampled
        allocator holds only those); None for a method that takes none."""
        return None

    def judged(self, result: TensionResult) -> TensionResult:
        """`result` with its status judged against [t_min, t_max], to 1e-9 × max(1, t_max)
        (the finite ones); "infeasible" kept."""
        if result.status != "infeasible":
            result.status = _status(result.tensions, self.t_min, self.t_max, self._status_tol)
        return result


_REGISTRY: dict[str, type[TensionMethod]] = {}
#: The registered method names, in the order of registration: "qp", then the paper's (a live
#: view: a method registered later appears in it).
METHODS = _REGISTRY.keys()
_COMMON_OPTIONS = ("t_min", "t_max", "num_cables")


def register(cls):
    """Class decorator: file a `TensionMethod` subclass under its `name` (`get_method`)."""
    if not (isinstance(cls, type) and issubclass(cls, TensionMethod)):
        raise TypeError(f"register: {cls!r} is not a TensionMethod subclass")
    if not cls.name or _REGISTRY.get(cls.name, cls) is not cls:
        raise ValueError(f"register: name {cls.name!r} of {cls.__name__} is empty or taken")
    _REGISTRY[cls.name] = cls
    return cls


def method_class(name) -> type[TensionMethod]:
    """The class registered as `name` (InputError naming the registered ones if none is)."""
    return _REGISTRY[one_of(name, "method", METHODS)]


def method_options(name) -> tuple[str, ...]:
    """The options of the method registered as `name`, besides t_min, t_max and num_cables:
    the keyword parameters of its constructor."""
    cls = method_class(name)
    return tuple(p.name for p in inspect.signature(cls.__init__).parameters.values()
                 if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)
                 and p.name not in ("self",) + _COMMON_OPTIONS)


def get_method(name, **options) -> TensionMethod:
    """The method registered as `name`, configured with `options` (t_min, t_max, num_cables and
    its own, `method_options`), e.g. `get_method("qp", t_min=0.0, t_max=10_000.0)`."""
    allowed = _COMMON_OPTIONS + method_options(name)
    unknown = [key for key in options if key not in allowed]
    if unknown:
        given = ", ".join(f"{key} = {options[key]!r}" for key in unknown)
        raise InputError(f"{given}: not an option of method {name!r}; its options are "
                         f"{', '.join(allowed)}")
    return _REGISTRY[name](**options)
