r"""Symbolic (sympy) checks of the fractional calculus fode is built on.

* Riemann-Liouville and Caputo derivatives with lower terminal :math:`t_*` computed from
  their definitions (Leszczynski, Eqs. 11-12): :math:`RL = \frac{d^n}{dt^n} I^{n-a} f` and
  :math:`C = I^{n-a} f^{(n)}` with :math:`n = \lfloor a \rfloor + 1`, where the fractional
  integral :math:`I^b` of a term is obtained from an integral that sympy itself evaluates
  (the Beta integral for powers, the lower incomplete gamma integral for exponentials).
* The transition formula Eq. (13),
  :math:`RL = \sum_{l<n} \frac{(t-t_*)^{l-a}}{\Gamma(l-a+1)} f^{(l)}(t_*) + C`, exactly for
  n = 1 and n = 2 on powers :math:`(t-t_*)^p` (rational p), polynomials and ``exp``.
* The power rule :math:`D^a t^b = \frac{\Gamma(b+1)}{\Gamma(b+1-a)} t^{b-a}` for symbolic
  ``a`` and ``b``.
* The Laplace-transform derivation of the contact-phase solution of
  :math:`m z'' + K D^a z = F`, its velocity :math:`z'` and the equivalent single-term
  oscillator :math:`D^{2-a} z = -\lambda z + (F/m)\, t^a/\Gamma(1+a)`.

Every check compares two sympy expressions by simplifying their difference to zero, and then
evaluates both at sample points as a second line of defence; the numeric points of the
fractional derivatives are computed independently with mpmath quadrature of the definitions.
:func:`run_symbolic_checks` returns one dict (``name``, ``passed``, ``detail``) per check.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Iterable, Sequence

import mpmath as mp
import sympy as sp

__all__ = [
    "fractional_integral",
    "riemann_liouville",
    "caputo",
    "transition_sum",
    "is_zero",
    "check_identity",
    "run_symbolic_checks",
]

#: symbols shared by the checks
t, tstar = sp.symbols("t t_star", real=True)
s = sp.symbols("s", positive=True)  # s = t - t*
_p = sp.symbols("p", positive=True)  # Laplace variable


# --------------------------------------------------------------------------------------------
# integrals that sympy evaluates once (cached): the engine of I^b
# --------------------------------------------------------------------------------------------
_b, _beta, _k, _x, _u = sp.symbols("b beta k x u", positive=True)


@functools.cache
def _beta_integral() -> sp.Expr:
    """int_0^1 u^b (1-u)^(beta-1) du, as evaluated by sympy (symbolic b, beta > 0)."""
    val = sp.integrate(_u**_b * (1 - _u) ** (_beta - 1), (_u, 0, 1), conds="none", meijerg=True)
    return sp.gammasimp(sp.hyperexpand(val))


@functools.cache
def _exp_integral() -> sp.Expr:
    """int_0^s x^(beta-1) exp(-k x) dx, as evaluated by sympy (symbolic beta, k, s > 0)."""
    return sp.integrate(_x ** (_beta - 1) * sp.exp(-_k * _x), (_x, 0, s), conds="none", meijerg=True)


def _split_term(term: sp.Expr, var: sp.Symbol) -> tuple[sp.Expr, str, sp.Expr]:
    """Write ``term`` as coeff * var^p ('pow', p) or coeff * exp(k var) ('exp', k)."""
    coeff, dep = term.as_independent(var, as_Add=False)
    dep = sp.powsimp(dep)
    if dep == 1:
        return coeff, "pow", sp.Integer(0)
    if dep == var:
        return coeff, "pow", sp.Integer(1)
    if dep.is_Pow and dep.base == var and not dep.exp.has(var):
        return coeff, "pow", dep.exp
    if isinstance(dep, sp.exp):
        k = sp.simplify(dep.args[0] / var)
        if not k.has(var):
            return coeff, "exp", k
    raise ValueError(
        f"fractional_integral: unsupported term {term!r}; "
        "allowed terms are c*s**p (p > -1) and c*exp(k*s) (k > 0)"
    )


def fractional_integral(expr: sp.Expr, var: sp.Symbol, order: sp.Expr) -> sp.Expr:
    r"""Riemann-Liouville integral :math:`I^b f` from ``var = 0``, term by term.

    .. math::

        I^b f(x) = \frac{1}{\Gamma(b)} \int_0^x (x - \xi)^{b-1} f(\xi)\, d\xi

    Powers use the Beta integral (substitution :math:`\xi = x u`); exponentials
    :math:`e^{k\xi}` use :math:`e^{kx} \int_0^x y^{b-1} e^{-ky}\, dy` (substitution
    :math:`y = x - \xi`). Both integrals are evaluated by sympy for symbolic parameters (once,
    then cached: the first call takes seconds).

    Parameters
    ----------
    expr : sympy.Expr
        A sum of terms ``c*var**p`` (:math:`p > -1`) and ``c*exp(k*var)`` (:math:`k > 0`).
    var : sympy.Symbol
        The integration variable (positive).
    order : sympy.Expr
        The order :math:`b > 0` (may be symbolic).

    Returns
    -------
    sympy.Expr

    Raises
    ------
    ValueError
        If a numeric ``order`` is not > 0, a power exponent is not > -1, a numeric ``k`` is
        not > 0, or a term is of another kind.

    Examples
    --------
    :math:`I^{1/2} x^2 = \frac{\Gamma(3)}{\Gamma(7/2)} x^{5/2} = \frac{16}{15\sqrt\pi} x^{5/2}`:

    >>> import sympy as sp
    >>> from fode.verification.symbolic import fractional_integral
    >>> x = sp.symbols("x", positive=True)
    >>> fractional_integral(x**2, x, sp.Rational(1, 2))
    16*x**(5/2)/(15*sqrt(pi))
    >>> fractional_integral(x, x, 1)
    x**2/2
    >>> fractional_integral(x**2, x, -1)
    Traceback (most recent call last):
        ...
    ValueError: order must be > 0, got -1
    """
    order = sp.sympify(order)
    if order.is_number and not order.is_positive:
        raise ValueError(f"order must be > 0, got {order}")
    out = sp.Integer(0)
    for term in sp.Add.make_args(sp.expand(expr)):
        if term == 0:
            continue
        coeff, kind, par = _split_term(term, var)
        if kind == "pow":
            if par.is_number and not par > -1:
                raise ValueError(f"power exponent must be > -1 for the integral to exist, got {par}")
            val = var ** (par + order) * _beta_integral().subs({_b: par, _beta: order}) / sp.gamma(order)
        else:
            if par.is_number and not par.is_positive:
                raise ValueError(f"exp(k*s) needs k > 0 in this engine, got k = {par}")
            val = (
                sp.exp(par * var)
                * _exp_integral().subs({_beta: order, _k: par}).subs(s, var)
                / sp.gamma(order)
            )
        out += coeff * val
    return out


def _n_of(alpha: sp.Expr) -> int:
    alpha = sp.nsimplify(alpha)
    if not (alpha.is_number and alpha > 0) or alpha.is_integer:
        raise ValueError(f"alpha must be a positive non-integer number, got {alpha}")
    return int(sp.floor(alpha)) + 1


def riemann_liouville(f: sp.Expr, alpha: sp.Expr, var: sp.Symbol = t, lower: sp.Expr = tstar) -> sp.Expr:
    r"""Riemann-Liouville derivative with lower terminal ``lower`` (equation 11 of Leszczynski's paper).

    .. math::

        {}^{RL}D^a f(t) = \frac{d^n}{dt^n} \frac{1}{\Gamma(n-a)}
            \int_{t_*}^t (t-\tau)^{n-a-1} f(\tau)\, d\tau, \qquad n = \lfloor a \rfloor + 1

    Parameters
    ----------
    f : sympy.Expr
        Function of ``var`` (powers of ``var - lower``, polynomials, exponentials).
    alpha : sympy.Expr
        Positive non-integer order (a number).
    var : sympy.Symbol, optional
        Time variable (default :data:`t`).
    lower : sympy.Expr, optional
        Lower terminal :math:`t_*` (default the symbol ``t_star``).

    Returns
    -------
    sympy.Expr

    Raises
    ------
    ValueError
        If ``alpha`` is not a positive non-integer number, or as :func:`fractional_integral`.

    Examples
    --------
    :math:`{}^{RL}D^{1/2}_0 1 = t^{-1/2}/\Gamma(1/2)` (not 0, unlike Caputo):

    >>> import sympy as sp
    >>> from fode.verification.symbolic import riemann_liouville, t
    >>> riemann_liouville(sp.Integer(1), sp.Rational(1, 2), lower=0)
    1/(sqrt(pi)*sqrt(t))
    >>> riemann_liouville(t, 1, lower=0)
    Traceback (most recent call last):
        ...
    ValueError: alpha must be a positive non-integer number, got 1
    """
    n = _n_of(alpha)
    g = sp.expand(f.subs(var, lower + s))
    res = sp.diff(fractional_integral(g, s, n - alpha), s, n)
    return res.subs(s, var - lower)


def caputo(f: sp.Expr, alpha: sp.Expr, var: sp.Symbol = t, lower: sp.Expr = tstar) -> sp.Expr:
    r"""Caputo derivative with lower terminal ``lower`` (equation 12 of Leszczynski's paper).

    .. math::

        {}^{C}D^a f(t) = \frac{1}{\Gamma(n-a)}
            \int_{t_*}^t (t-\tau)^{n-a-1} f^{(n)}(\tau)\, d\tau, \qquad n = \lfloor a \rfloor + 1

    Parameters
    ----------
    f, alpha, var, lower
        As in :func:`riemann_liouville`.

    Returns
    -------
    sympy.Expr

    Raises
    ------
    ValueError
        As :func:`riemann_liouville`.

    Examples
    --------
    Power rule :math:`D^{1/2} t^2 = \frac{\Gamma(3)}{\Gamma(5/2)} t^{3/2} = \frac{8}{3\sqrt\pi} t^{3/2}`:

    >>> import sympy as sp
    >>> from fode.verification.symbolic import caputo, t
    >>> caputo(t**2, sp.Rational(1, 2), lower=0)
    8*t**(3/2)/(3*sqrt(pi))
    >>> caputo(sp.Integer(1), sp.Rational(1, 2), lower=0)
    0
    """
    n = _n_of(alpha)
    g = sp.expand(sp.diff(f, var, n).subs(var, lower + s))
    return fractional_integral(g, s, n - alpha).subs(s, var - lower)


def transition_sum(f: sp.Expr, alpha: sp.Expr, var: sp.Symbol = t, lower: sp.Expr = tstar) -> sp.Expr:
    r"""The initial-condition sum of the transition formula (13), :math:`\sum_{l<n} \frac{(t-t_*)^{l-a}}{\Gamma(l-a+1)} f^{(l)}(t_*)`.

    It is the difference :math:`{}^{RL}D^a f - {}^{C}D^a f`.

    Parameters
    ----------
    f, alpha, var, lower
        As in :func:`riemann_liouville`.

    Returns
    -------
    sympy.Expr

    Raises
    ------
    ValueError
        If ``alpha`` is not a positive non-integer number.

    Examples
    --------
    For :math:`f = t^2 + 1`, :math:`a = 1/2`, :math:`t_* = 0` only :math:`f(0) = 1` enters:

    >>> import sympy as sp
    >>> from fode.verification.symbolic import caputo, riemann_liouville, t, transition_sum
    >>> f, a = t**2 + 1, sp.Rational(1, 2)
    >>> transition_sum(f, a, lower=0)
    1/(sqrt(pi)*sqrt(t))
    >>> sp.simplify(riemann_liouville(f, a, lower=0) - caputo(f, a, lower=0) - transition_sum(f, a, lower=0))
    0
    """
    n = _n_of(alpha)
    return sum(
        ((var - lower) ** (k - alpha) / sp.gamma(k - alpha + 1) * sp.diff(f, var, k).subs(var, lower))
        for k in range(n)
    )


# --------------------------------------------------------------------------------------------
# comparison machinery (each check must be able to fail)
# --------------------------------------------------------------------------------------------
def _canonical_gamma(expr: sp.Expr) -> sp.Expr:
    """Rewrite gamma(q), q rational, as gamma(frac(q)) times the rational factor of the
    recurrence Gamma(x+1) = x Gamma(x), so that sympy sees e.g. Gamma(-1/3) = -3 Gamma(2/3)."""

    def canon(g):
        q = g.args[0]
        m = sp.floor(q)
        f = q - m
        if f == 0:
            return g
        out = sp.gamma(f)
        if m >= 0:
            for j in range(int(m)):
                out *= f + j
        else:
            for j in range(int(m), 0):
                out /= f + j
        return out

    return expr.replace(lambda e: isinstance(e, sp.gamma) and e.args[0].is_Rational, canon)


def is_zero(expr: sp.Expr) -> bool:
    r"""True when sympy simplifies ``expr`` to exactly zero (a chain of cheap to costly steps).

    Parameters
    ----------
    expr : sympy.Expr

    Returns
    -------
    bool
        False means "not shown to be zero", not "non-zero".

    Examples
    --------
    :math:`\Gamma(-1/3) = -3\,\Gamma(2/3)` (from :math:`\Gamma(x+1) = x\Gamma(x)`):

    >>> import sympy as sp
    >>> from fode.verification.symbolic import is_zero
    >>> is_zero(sp.gamma(sp.Rational(-1, 3)) + 3 * sp.gamma(sp.Rational(2, 3)))
    True
    >>> is_zero(sp.gamma(sp.Rational(1, 3)) - 3 * sp.gamma(sp.Rational(2, 3)))
    False
    """
    steps: Sequence[Callable[[sp.Expr], sp.Expr]] = (
        sp.expand,
        lambda e: sp.expand(_canonical_gamma(e)),
        lambda e: sp.gammasimp(sp.expand(sp.powsimp(sp.expand_power_exp(e)))),
        lambda e: sp.cancel(sp.together(sp.expand_power_exp(sp.powsimp(e)))),
        sp.simplify,
    )
    e = sp.sympify(expr)
    for step in steps:
        e = step(e)
        if e == 0:
            return True
    return False


def _numeric_mismatch(lhs: sp.Expr, rhs: sp.Expr, points: Iterable[dict], dps: int = 30) -> float:
    """Largest relative difference |lhs - rhs| / (1 + |lhs|) over the points (mpmath evalf)."""
    worst = 0.0
    for pt in points:
        a = complex(sp.N(lhs.subs(pt), dps))
        b = complex(sp.N(rhs.subs(pt), dps))
        worst = max(worst, abs(a - b) / (1.0 + abs(a)))
    return worst


def check_identity(name: str, lhs: sp.Expr, rhs: sp.Expr, points: Iterable[dict], tol: float = 1e-20) -> dict:
    """Check ``lhs == rhs`` symbolically and numerically.

    Passes when the difference simplifies to zero (:func:`is_zero`) AND the two sides agree to
    ``tol`` (relative, :math:`|l - r|/(1 + |l|)`) at the sample ``points`` (substitution dicts,
    evaluated at 30 digits).

    Parameters
    ----------
    name : str
    lhs, rhs : sympy.Expr
    points : iterable of dict
        At least one point is needed for the check to pass.
    tol : float, optional
        Numeric tolerance (default 1e-20).

    Returns
    -------
    dict
        ``{"name": str, "passed": bool, "detail": str}``.

    Examples
    --------
    >>> import sympy as sp
    >>> from fode.verification.symbolic import check_identity
    >>> x = sp.symbols("x", positive=True)
    >>> r = check_identity("Gamma recurrence", sp.gamma(x + 1), x * sp.gamma(x), [{x: sp.Rational(5, 2)}])
    >>> print(r["passed"], "|", r["detail"])
    True | symbolic difference simplifies to 0; numeric max rel. diff 0.0e+00 at 1 points (tol 1e-20)
    >>> check_identity("wrong", sp.gamma(x + 1), sp.gamma(x), [{x: sp.Rational(5, 2)}])["passed"]
    False
    """
    symbolic = is_zero(lhs - rhs)
    pts = list(points)
    mismatch = _numeric_mismatch(lhs, rhs, pts) if pts else float("nan")
    numeric = bool(pts) and mismatch <= tol
    detail = (
        f"symbolic difference {'simplifies to 0' if symbolic else 'does NOT simplify to 0'}; "
        f"numeric max rel. diff {mismatch:.1e} at {len(pts)} points (tol {tol:.0e})"
    )
    return {"name": name, "passed": bool(symbolic and numeric), "detail": detail}


# --------------------------------------------------------------------------------------------
# independent numeric definitions (mpmath quadrature), the second line of defence
# --------------------------------------------------------------------------------------------
def _frac_integral_numeric(f: Callable, b: float, t0: float, t1) -> mp.mpf:
    """I^b f (t1) from the definition by mpmath quadrature, with the substitution
    tau = t1 - (t1 - t0) u^(1/b), which turns (t1-tau)^(b-1) dtau into a constant times du."""
    h = t1 - t0
    return h**b / (b * mp.gamma(b)) * mp.quad(lambda u: f(t1 - h * u ** (1 / mp.mpf(b))), [0, 1])


def _rl_numeric(f: Callable, alpha: float, t0: float, t1: float) -> mp.mpf:
    """Eq. (11) numerically: d^n/dt^n of the quadrature of I^(n-a) f (mpmath finite differences)."""
    n = int(mp.floor(alpha)) + 1
    return mp.diff(lambda tt: _frac_integral_numeric(f, n - alpha, t0, tt), t1, n)


def _caputo_numeric(dnf: Callable, alpha: float, t0: float, t1: float) -> mp.mpf:
    """Eq. (12) numerically: quadrature of I^(n-a) applied to ``dnf`` = f^(n) (given)."""
    n = int(mp.floor(alpha)) + 1
    return _frac_integral_numeric(dnf, n - alpha, t0, t1)


# --------------------------------------------------------------------------------------------
# the checks
# --------------------------------------------------------------------------------------------
_ORDERS = {
    1: [sp.Rational(1, 3), sp.Rational(1, 2), sp.Rational(3, 4)],
    2: [sp.Rational(4, 3), sp.Rational(3, 2), sp.Rational(7, 4)],
}
#: exponents p with f = (t-t*)^p in C^(n-1) near t* and f^(n) integrable (p integer < n or p > n-1)
_POWERS = {
    1: [sp.Integer(0), sp.Integer(1), sp.Integer(2), sp.Rational(1, 2), sp.Rational(5, 3)],
    2: [sp.Integer(0), sp.Integer(1), sp.Integer(3), sp.Rational(3, 2), sp.Rational(7, 3)],
}
_TSTAR = sp.Rational(3, 10)
_T_POINTS = [sp.Rational(9, 10), sp.Rational(17, 10)]


def _families(n: int) -> list[tuple[str, sp.Expr]]:
    fams = [(f"(t-t*)^{p}", (t - tstar) ** p) for p in _POWERS[n]]
    fams += [
        ("3t^3 - 2t + 5", 3 * t**3 - 2 * t + 5),
        ("t^2 - t^4/7", t**2 - t**4 / 7),
        ("exp(t)", sp.exp(t)),
        ("exp(2t)", sp.exp(2 * t)),
    ]
    return fams


def _transition_checks(n: int, spot: bool = True) -> list[dict]:
    """Eq. (13) for every family function and every order with this n; one dict per order."""
    out = []
    for alpha in _ORDERS[n]:
        failures, worst_num = [], 0.0
        for label, f in _families(n):
            lhs = riemann_liouville(f, alpha)
            rhs = transition_sum(f, alpha) + caputo(f, alpha)
            pts = [{tstar: _TSTAR, t: tv} for tv in _T_POINTS]
            res = check_identity(label, lhs, rhs, pts)
            if not res["passed"]:
                failures.append(f"{label}: {res['detail']}")
        # independent numeric definition check (mpmath quad) on two family members
        if spot:
            t0, t1 = float(_TSTAR), float(_T_POINTS[0])
            fams = _families(n)
            for label, f in (fams[4], fams[-2]) if alpha == _ORDERS[n][0] else (fams[-1],):
                fl = sp.lambdify(t, f.subs(tstar, _TSTAR), "mpmath")
                dnf = sp.lambdify(t, sp.diff(f, t, n).subs(tstar, _TSTAR), "mpmath")
                with mp.workdps(20):
                    rl_num = _rl_numeric(fl, mp.mpf(alpha.p) / alpha.q, t0, t1)
                    c_num = _caputo_numeric(dnf, mp.mpf(alpha.p) / alpha.q, t0, t1)
                rl_sym = complex(sp.N(riemann_liouville(f, alpha).subs({tstar: _TSTAR, t: _T_POINTS[0]}), 20))
                c_sym = complex(sp.N(caputo(f, alpha).subs({tstar: _TSTAR, t: _T_POINTS[0]}), 20))
                err = max(
                    abs(complex(rl_num) - rl_sym) / (1 + abs(rl_sym)),
                    abs(complex(c_num) - c_sym) / (1 + abs(c_sym)),
                )
                worst_num = max(worst_num, err)
                if err > 1e-10:
                    failures.append(f"{label}: sympy vs mpmath-quad definitions differ by {err:.1e}")
        nf = len(_families(n))
        out.append(
            {
                "name": f"Eq. (13) RL = IC sum + Caputo, n={n}, alpha={alpha}",
                "passed": not failures,
                "detail": (
                    f"{nf} functions (powers, polynomials, exp), t*={_TSTAR}; "
                    f"definitions vs mpmath quad: max rel. diff {worst_num:.1e}"
                    + ("" if not failures else "; FAILED: " + " | ".join(failures))
                ),
            }
        )
    return out


def _power_rule_checks() -> list[dict]:
    """D^a (t-t*)^b = Gamma(b+1)/Gamma(b+1-a) (t-t*)^(b-a), symbolic a and b, RL and Caputo."""
    out = []
    b = sp.symbols("b", positive=True)
    for n in (1, 2):
        a = sp.symbols("a", positive=True)
        # a = n - 1 + theta, theta in (0, 1): RL from the definition with symbolic orders
        theta = sp.symbols("theta", positive=True)
        alpha = n - 1 + theta
        expected = sp.gamma(b + 1) / sp.gamma(b + 1 - alpha) * s ** (b - alpha)
        rl = sp.diff(fractional_integral(s**b, s, n - alpha), s, n)
        pts = [
            {b: sp.Rational(7, 3), theta: sp.Rational(2, 5), s: sp.Rational(6, 5)},
            {b: sp.Rational(13, 4), theta: sp.Rational(5, 7), s: sp.Rational(1, 3)},
        ]
        r = check_identity(f"power rule RL D^a s^b, n={n} (symbolic a, b)", rl, expected, pts)
        out.append(r)
        # Caputo: needs b > n - 1; write b = n - 1 + c with c > 0
        c = sp.symbols("c", positive=True)
        bb = n - 1 + c
        expected_c = sp.gamma(bb + 1) / sp.gamma(bb + 1 - alpha) * s ** (bb - alpha)
        cap = fractional_integral(sp.diff(s**bb, s, n), s, n - alpha)
        pts_c = [
            {c: sp.Rational(4, 3), theta: sp.Rational(2, 5), s: sp.Rational(6, 5)},
            {c: sp.Rational(1, 4), theta: sp.Rational(5, 7), s: sp.Rational(9, 4)},
        ]
        out.append(
            check_identity(
                f"power rule Caputo D^a s^b, n={n}, b > n-1 (symbolic a, b)", cap, expected_c, pts_c
            )
        )
        del a
    # independent numeric check of the power rule against mpmath quadrature of Eq. (11)
    worst = 0.0
    with mp.workdps(25):
        for alpha, bval in ((mp.mpf(2) / 5, mp.mpf(17) / 10), (mp.mpf(8) / 5, mp.mpf(5) / 2)):
            num = _rl_numeric(lambda x, bv=bval: x**bv, alpha, 0, mp.mpf(4) / 5)
            ex = mp.gamma(bval + 1) / mp.gamma(bval + 1 - alpha) * (mp.mpf(4) / 5) ** (bval - alpha)
            worst = max(worst, float(abs(num - ex) / abs(ex)))
    out.append(
        {
            "name": "power rule vs mpmath quadrature of Eq. (11)",
            "passed": worst < 1e-10,
            "detail": f"(a, b) = (0.4, 1.7), (1.6, 2.5) at t = 0.8: max rel. diff {worst:.1e}",
        }
    )
    return out


def _laplace_checks() -> list[dict]:
    """Laplace-transform derivation of the contact-phase solution of m z'' + K D^a z = F."""
    out = []
    p = _p
    a, m, K, F, v0, lam = sp.symbols("a m K F v0 lambda", positive=True)
    bsym, gsym = sp.symbols("b g", positive=True)
    k = sp.symbols("k", integer=True, nonnegative=True)
    c = sp.symbols("c", positive=True)
    pts_p = [
        {
            p: sp.Rational(7, 3),
            a: sp.Rational(2, 5),
            m: sp.Rational(3, 2),
            K: sp.Rational(5, 4),
            F: sp.Rational(-2, 3),
            v0: sp.Rational(4, 5),
            lam: sp.Rational(5, 6),
        },
        {
            p: sp.Rational(11, 2),
            a: sp.Rational(4, 5),
            m: sp.Rational(1, 3),
            K: 3,
            F: sp.Rational(7, 5),
            v0: sp.Rational(3, 7),
            lam: sp.Rational(9, 4),
        },
    ]

    # (1) L[s^(c-1)/Gamma(c)] = p^(-c), from sympy's laplace_transform
    lt_pow = sp.laplace_transform(s ** (c - 1) / sp.gamma(c), s, p, noconds=True)
    out.append(
        check_identity(
            "Laplace L[s^(c-1)/Gamma(c)] = p^(-c)",
            lt_pow,
            p ** (-c),
            [{c: sp.Rational(5, 3), p: sp.Rational(7, 3)}, {c: sp.Rational(1, 4), p: 5}],
        )
    )

    # (2) L[s^(b-1) E_{g,b}(-lam s^g)] = p^(g-b)/(p^g + lam), term by term + geometric sum
    term_k = lt_pow.subs(c, gsym * k + bsym) * (-lam) ** k  # L of (-lam)^k s^(gk+b-1)/Gamma(gk+b)
    ratio = sp.simplify(term_k.subs(k, k + 1) / term_k)  # common ratio q = -lam p^(-g)
    q = sp.symbols("q")
    geo = sp.summation(q**k, (k, 0, sp.oo))
    geo = geo.args[0][0] if isinstance(geo, sp.Piecewise) else geo
    lt_ml = term_k.subs(k, 0) * geo.subs(q, ratio)
    known = p ** (gsym - bsym) / (p**gsym + lam)
    pts_ml = [
        {p: sp.Rational(7, 3), gsym: sp.Rational(3, 2), bsym: 2, lam: sp.Rational(5, 6)},
        {p: 4, gsym: sp.Rational(8, 5), bsym: 3, lam: sp.Rational(9, 4)},
    ]
    r = check_identity(
        "Laplace L[s^(b-1) E_{g,b}(-lam s^g)] = p^(g-b)/(p^g+lam) (|lam p^-g| < 1)", lt_ml, known, pts_ml
    )
    r["detail"] += f"; common ratio of the term series: {ratio}"
    out.append(r)

    # (3) Caputo rule in Laplace space, 0 < a < 1: L[I^(1-a) f'] = p^a Z - p^(a-1) z(0),
    #     from the convolution theorem with sympy's transforms of s^(-a)/Gamma(1-a) and f'
    fz = sp.Function("z")
    Zs, z0, z1 = sp.symbols("Z z0 z1")
    lt_kernel = sp.laplace_transform(s ** (-a) / sp.gamma(1 - a), s, p, noconds=True)
    lt_d1 = sp.laplace_transform(fz(s).diff(s), s, p, noconds=True)
    lt_d2 = sp.laplace_transform(fz(s).diff(s, 2), s, p, noconds=True)

    def _plain(e):  # replace LaplaceTransform(z) -> Z and the initial values by symbols
        e = e.replace(lambda x: isinstance(x, sp.LaplaceTransform), lambda x: Zs)
        e = e.replace(lambda x: isinstance(x, sp.Subs), lambda x: z1)
        return e.subs(fz(0), z0)

    lt_caputo = sp.expand(lt_kernel * _plain(lt_d1))
    out.append(
        check_identity(
            "Laplace of the Caputo derivative, 0<a<1: p^a Z - p^(a-1) z(0)",
            lt_caputo,
            p**a * Zs - p ** (a - 1) * z0,
            [{**pt, Zs: sp.Rational(1, 7), z0: sp.Rational(2, 9)} for pt in pts_p],
        )
    )

    # (4) contact phase m z'' + K D^a z = F, z(0) = 0, z'(0) = v0, solved in Laplace space
    lt_F = sp.laplace_transform(F, s, p, noconds=True)
    eq = sp.Eq(m * _plain(lt_d2) + K * lt_caputo, lt_F).subs({z0: 0, z1: v0})
    Z_eq = sp.solve(eq, Zs)[0]
    g = 2 - a

    def known_b(bv):
        return known.subs({gsym: g, bsym: bv, lam: K / m})

    Z_claim = v0 * known_b(2) + F / m * known_b(3)
    out.append(
        check_identity(
            "contact phase: L[v0 s E_{g,2} + (F/m) s^2 E_{g,3}] solves "
            "m z'' + K D^a z = F (g = 2-a, lam = K/m)",
            Z_eq,
            Z_claim,
            pts_p,
        )
    )

    # (5) z'(s) = v0 E_{g,1}(-lam s^g) + (F/m) s E_{g,2}(-lam s^g)
    #     (a) termwise: d/ds s^(gk+b-1)/Gamma(gk+b) = s^(gk+b-2)/Gamma(gk+b-1), symbolic k
    kk = sp.symbols("kk", positive=True)
    termd = sp.diff(s ** (gsym * kk + bsym - 1) / sp.gamma(gsym * kk + bsym), s)
    out.append(
        check_identity(
            "termwise d/ds [s^(b-1) E_{g,b}(-lam s^g)] = s^(b-2) E_{g,b-1}(-lam s^g)",
            termd,
            s ** (gsym * kk + bsym - 2) / sp.gamma(gsym * kk + bsym - 1),
            [
                {gsym: sp.Rational(3, 2), bsym: 2, kk: 3, s: sp.Rational(5, 7)},
                {gsym: sp.Rational(6, 5), bsym: 3, kk: 2, s: sp.Rational(9, 4)},
            ],
        )
    )
    #     (b) in Laplace space: p Z - z(0) equals the transform of the claimed z'
    Zd_claim = v0 * known_b(1) + F / m * known_b(2)
    out.append(
        check_identity(
            "contact phase velocity: p Z - z(0) = L[v0 E_{g,1} + (F/m) s E_{g,2}]",
            p * Z_eq - 0,
            Zd_claim,
            pts_p,
        )
    )

    # (6) the single-term oscillator D^(2-a) z = -lam z + (F/m) s^a/Gamma(1+a), 1 < 2-a < 2:
    #     Caputo rule for n = 2 from the convolution theorem, then the same Z
    lt_kernel2 = sp.laplace_transform(s ** (1 - g) / sp.gamma(2 - g), s, p, noconds=True)
    lt_caputo2 = sp.expand(lt_kernel2 * _plain(lt_d2)).subs({z0: 0, z1: v0})
    lt_force = sp.laplace_transform(s**a / sp.gamma(1 + a), s, p, noconds=True)
    Z_osc = sp.solve(sp.Eq(lt_caputo2, -(K / m) * Zs + F / m * lt_force), Zs)[0]
    out.append(
        check_identity(
            "single-term oscillator D^(2-a) z = -lam z + (F/m) t^a/Gamma(1+a) "
            "has the contact-phase transform",
            Z_osc,
            Z_eq,
            pts_p,
        )
    )
    return out


def _laplace_numeric_check() -> dict:
    """Second line of defence for the ML transform: mpmath quadrature of
    int_0^inf exp(-p s) s^(b-1) E_{g,b}(-lam s^g) ds against p^(g-b)/(p^g + lam),
    with the Mittag-Leffler function from the mpmath reference (fode.verification.reference)."""
    name = "Laplace transform of s^(b-1) E_{g,b}(-lam s^g) by mpmath quadrature"
    try:
        from fode.verification.reference import mittag_leffler_mp
    except ImportError as exc:  # the reference is a separate module; its absence is a failure
        return {"name": name, "passed": False, "detail": f"reference unavailable: {exc}"}
    worst = 0.0
    with mp.workdps(20):
        for g, b, lam, p in ((1.5, 2, 1.0, 3.0), (1.5, 3, 1.0, 3.0), (1.2, 1, 2.0, 4.0)):

            def f(x, g=g, b=b, lam=lam, p=p):
                return mp.exp(-p * x) * x ** (b - 1) * mittag_leffler_mp(-lam * x**g, g, b, dps=20)

            num = mp.quad(f, [0, 1, 4, 12, 40])
            ex = mp.mpf(p) ** (g - b) / (mp.mpf(p) ** g + lam)
            worst = max(worst, float(abs(num - ex) / abs(ex)))
    return {
        "name": name,
        "passed": worst < 1e-10,
        "detail": f"(g,b,lam,p) = (1.5,2,1,3), (1.5,3,1,3), (1.2,1,2,4): max rel. diff {worst:.1e}",
    }


def run_symbolic_checks() -> list[dict]:
    """Run every symbolic check of the module.

    Returns
    -------
    list of dict
        One dict per check, with ``name``, ``passed`` (bool) and ``detail``; a check group that
        raises is recorded as a failed check, never a silent pass.

    Examples
    --------
    Slow (sympy integrals and Laplace transforms: minutes), hence skipped here:

    >>> from fode.verification.symbolic import run_symbolic_checks
    >>> results = run_symbolic_checks()  # doctest: +SKIP
    >>> all(r["passed"] for r in results)  # doctest: +SKIP
    True
    """
    results: list[dict] = []
    for group in (
        _power_rule_checks,
        lambda: _transition_checks(1),
        lambda: _transition_checks(2),
        _laplace_checks,
        lambda: [_laplace_numeric_check()],
    ):
        try:
            results.extend(group())
        except Exception as exc:  # an exception is a failed check, never a silent pass
            results.append(
                {
                    "name": getattr(group, "__name__", "check group"),
                    "passed": False,
                    "detail": f"raised {type(exc).__name__}: {exc}",
                }
            )
    for r in results:
        r["passed"] = bool(r["passed"])
    return results
