"""Error-controlled adaptive product integration for Caputo systems (``fode.solve`` without ``h``).

Orders
------
Every order in ``(0, 2]`` is served by product integration for orders in ``(0, 1]``: a component
of order ``a`` in ``(1, 2]`` is split exactly into ``y' = v`` (order 1) and ``D^(a-1) v = f``
(order ``a - 1``, ``v(t0) = y'(t0)``), since the Caputo derivative satisfies
``D^a y = D^(a-1) (y')``. Each component of order ``a < 1`` is

    y_i(T) = y_i(t0) + 1/Gamma(a) int_{t0}^T (T-s)^(a-1) f_i(s, y(s)) ds,

integrated on the non-uniform grid with ``f`` interpolated on each interval (the kernel is
integrated exactly, :func:`fode.solvers.weights.interval_moments`); order-1 components use the
same rules in their local (memoryless) form.

The half ``y`` of an order ``a = 1 + b`` in (1, 2) is not integrated by the trapezoid rule on
``v``'s node values (whose local error ``~ h^3 v''`` follows ``v - v0 ~ t^b`` on the start,
``v'' ~ t^(b-2)``), but exactly on ``v``'s own representation: ``v(s) = v0 + I^b[f~](s)``, ``f~``
the piecewise-linear ``f`` of the run, so

    y(T) = y(t_n) + h v0 + I^(1+b)[f~](T) - I^(1+b)[f~](t_n),

which is the product trapezoid rule of order ``1 + b`` (kernel ``(T - s)^b / Gamma(1 + b)``,
the uniform ``pece``'s) on the same ``f~``, of error ``O(h^2)`` on a uniform mesh without a
start term of its own. Its parts are those of ``v``'s step: on the window's intervals the
moments of order ``1 + b`` at ``T`` minus those at ``t_n`` (:func:`_half_window_weights`), on
the new interval the moments of order ``1 + b``, and on the absorbed intervals ``v``'s
exponential moments ``U_l`` (held at ``t_n``, "History") integrated over the step,
``int_0^h sum_l w_l e^(-lam_l u) U_l du = sum_l w_l (A0 + A1)_l U_l`` (``A0 + A1 =
int_0^h e^(-lam_l u) du``, :func:`.soe.absorb_factors`; :meth:`_Engine._half_factors`). The
reduced right-hand side of such a ``y`` is ``f`` itself (the same column of values as its
``v``'s, whose exponential moments are therefore ``y``'s column of ``U``). ``v`` itself reaches
neither ``y`` nor ``f``, so ``pece`` and ``pi-rect`` do not step it (its rule has weight 0 on
``f(T)``: its column keeps ``v(t0)``, and an order group that holds only such ``v`` computes no
window weights or moments of its own) and it takes no part in the error norm; ``pi-trap``'s
Newton solve still carries it. An order exactly 2 keeps
``y' = v`` with the trapezoid rule on ``v``: there ``v`` is smooth and the rule's error has no
start term. The direct rule with ``b = 1`` (``y_n + h v_n + h^2 (f_n / 3 + f(T) / 6)``) was
measured: under the weight derived below for ``b < 1`` (with its open-loop carry ``t - s``),
``D^2 y = -y`` on ``[0, 2 pi]`` and ``[0, 10]`` at rtol 1e-6 took 1.37x and 1.76x the steps
with its error at 0.15 and 0.10 tolerances (0.94, 0.96 now): an undamped oscillation carries
its errors like ``sin(t - s)``, not like ``t - s``. At equal error it would need about 0.55x the
steps, with a weight that knew the oscillation's carry.

Methods and their local error estimates
---------------------------------------
Let the new step be ``[t_n, T]``, ``h = T - t_n``, ``h' = t_n - t_(n-1)``, and ``M1`` the weight of
``f(T)`` in the trapezoid rule of the last interval (``h/2`` for order 1).

* ``pece``: predictor = ``f`` constant (``f_n``) on the new interval, corrector = ``f`` linear
  through ``f_n`` and ``f(T, y^P)``; then ``f(T, y^C)`` is evaluated (P E C E). The corrector
  is repeated (P (EC)^m E, ``m <= corrector_iterations``, default :data:`.control.MAX_CORRECTIONS`) while the
  next correction would still move ``y`` by more than a tenth of the tolerance and the
  corrections contract: for small orders ``M1 ~ h^a/Gamma(a+2)`` is close to 1 and a single
  correction leaves a defect of order ``h^(1+2a)``, which would dominate the step count. Its
  error is the product-trapezoid interpolation error of the new interval plus the corrector's
  defect ``y^C - y^trap ~ M1 (f(T, y^(m-1)) - f(T, y^C))``, ``y^(m-1)`` the last corrector input. For the first term, the quadratic through
  ``f_(n-1), f_n, f(T)`` differs from the line through the last two by
  ``f[t_(n-1), t_n, T] (s - t_n)(s - T)``, whose kernel integral over the new interval is
  ``-f[t_(n-1), t_n, T] h^(a+2) a / Gamma(a+3)`` (with ``u = T - s``:
  ``int_0^h u^a (h-u) du / Gamma(a) = h^(a+2) B(a+1, 2) / Gamma(a)``; for ``a = 1`` it is the
  trapezoid rule's ``h^3 f''/12``). So

      est = f[t_(n-1), t_n, T] h^(a+2) a / Gamma(a+3) + M1 (f(T, y^P) - f(T, y^C)),

  of order ``h^(a+2)`` where ``f`` is smooth. On the first step there is no ``f_(n-1)``: the
  estimate is ``y^C - y^P = M1 (f(T, y^P) - f_0)``, the embedded rectangle rule inside the
  trapezoid. On the Caputo start ``y ~ y0 + c t^a``, ``f(t) - f_0 ~ t^a``, so the first step's
  error and its estimate both behave like ``h^(2a)`` (the estimate overstates the trapezoid's
  error by a bounded factor, ``Gamma(a+1)/Gamma(2a+1)`` against
  ``Gamma(a+1)/Gamma(2a+1) - 1/Gamma(a+2)`` for ``f = t^a``: about 7x for ``a = 0.5``); later
  steps on the graded start see ``f'' ~ t^(a-2)``, which the divided difference measures.
* ``pi-trap``: the implicit product trapezoid rule (Newton). ``est`` is the first term above
  (first step: ``M1 (f(T, y) - f_0)``), a defect of the stage equation ``y = base + M1 f(T, y)``;
  what is controlled is the error it leaves in ``y`` once the memory has carried it, filtered
  by ``J = df/dy`` (see "Stiff modes" below): stiff decaying modes then do not hold the step
  down.
* ``pi-rect``: the explicit product rectangle rule (``f`` constant, left end, on every
  interval); ``est = M1 (f(T, y) - f_n)``, the difference to the trapezoid on the new interval,
  of order ``h^(a+1)`` (``h^(2a)`` on the first step).

The FLMMs (``flmm-trap``, ``flmm-bdf2``) are convolution quadratures: their weights come from
the generating function of a multistep method on a *uniform* grid, so they have no adaptive
form and ask for ``h`` or ``n_steps``.

With the option ``starting_correction=True`` (``pece`` and ``pi-trap``, one order ``a`` in
(0, 1) for every component) each step adds the rule's exact defects for the powers
``t^gamma``, ``gamma`` in {a, 2a, ..., 1}, of the solution's start, times coefficients refitted
at every step from the nodes' ``f``, and ``est`` is the estimate above of ``f`` less those powers:
the rule integrates the smoother remainder (:mod:`.starting_correction`). One-component ``pece``
runs carry it on the float path (:meth:`_Engine._scalar_correction`) and in its compiled loop
(:mod:`.kernels.adaptive_scalar`), the others on the array path of :meth:`_Engine.attempt`.
Once the coefficients stay fixed, a one-component ``pece`` run folds the fitted powers into its
own history and integrates the remainder directly
(:meth:`.starting_correction.ScalarCorrection.fold`).

Stiff modes
-----------
For ``pi-trap`` the weighted estimate ``W est`` (``W = ((T - t0)/h)^a``, the per-unit-step
weight of "Controller") is filtered to ``(I - diag(g_a W M1) J)^(-1) W est`` where the
eigenvalues of ``J`` are real and <= 0 (else with ``M1`` alone, the step's own filter), never
larger than
``|W est|`` per component (with the gain ``g_a`` derived below). Derivation, for one mode
``f = lam y`` of order ``a``: the defects ``d_j`` of all steps reach ``y(t)`` through the kernel, ``tau(t) ~ sum_j d_j ((t - t_j)/h_j)^(a-1)``,
and the error ``e`` solves the linearised integral equation ``e = lam I^a e + tau``. Lump the
carried defects into one interval that spans the run, as the weight does (``W d`` has the size
of ``tau`` on the graded mesh): its stage weight is ``W M1 ~ (T - t0)^a / Gamma(a+2)``, and the
lumped stage equation ``e = W d + lam W M1 e`` gives ``e = W d / (1 - lam W M1)``. Where
``|lam| (T - t0)^a`` is small (times shorter than the mode's own scale ``|lam|^(-1/a)``) this is
the per-unit-step weight ``W d``; where it is large (the stiff regime), ``e -> -d / (lam M1)``:
the step's own defect through its own stage (Shampine's filter, as in Radau5), independent of
``W``, so the step follows the accuracy of the slow solution, not the stiff mode (the memory of a
damped mode does not accumulate the defects). The cap at ``|W est|`` keeps a growing mode
(``1 - lam W M1`` near 0) from being amplified.

The stiff limit itself is exact: for ``lam -> -inf`` the error solves the discrete Abel
equation ``Q_n[e] = -I^a[P y - y](t_n)`` (``Q_n`` the product trapezoid rule, ``P y`` the
piecewise-linear interpolant), whose right side is the Abel integral of the interpolation
bubbles of mean ``y'' h^2 / 12``; on a locally uniform mesh its solution is
``e_n = -y'' h^2/12 (1 + O((h/t)^a))``, for every order (for ``a = 1`` the trapezoid rule's
``h^2 y''/12``). The filtered estimate tends to ``-d/(lam M1) = -y'' h^2 a/(2 (a + 2))``
(``d = lam y'' h^(a+2) a/Gamma(a+3)``, ``M1 = h^a/Gamma(a+2)``), off by ``6a/(a+2)``; so the
stiff limit of ``(I - diag(6a/(a+2) W M1) J)^(-1) W est`` is the exact ``-(a+2) d/(6a lam M1)``.
One more factor sets the level of the stiff regime. The PI controller settles where the norm of
the weighted estimate is ``theta = safety^(k/(k1 - k2))`` (:attr:`.control.PIController.settle_level`,
0.23 for ``k = 2``; "Controller"). In the non-stiff regime that margin is needed: the carried
defects add up, ``tau ~ c sum_j h_j t_j^(-a) (t - t_j)^(a-1)``, a multiple ``B(a, 1-a) = pi/sin(pi a)``
of the level ``c`` at most. In the stiff regime the error is the local one, not a sum, and the
filtered estimate measures it: the filter is applied with ``g_a = 6a/(a+2) rho / theta``, whose
stiff limit ``-d/(g_a lam M1) = (theta / rho) e`` the controller holds at ``theta``, so the error
``e`` is held at ``rho`` times the tolerance scale, for every order. ``rho = 1.5``
(``_STIFF_LEVEL``) is a choice: with the trapezoid's local error ``e ~ y'' h^2 / 12`` on the
graded tail (``h ~ t``) the steps per decade fall like ``rho^(-1/2)``, and the stiff regime's
error stays within a small factor of the tolerance (the gain ``6a/(a+2) B(a, 1-a)`` used
before, capped at 10, held it at ``0.23 B(a, 1-a)``: 0.7 to 2.3 tolerances over the orders).
This level is ``pi-trap``'s, the A-stable scheme that reaches the stiff limit.
A system with a half of an order in (1, 2) ("Orders") is filtered with ``M1`` alone: its mode
``f = lam y`` of order ``1 + b`` oscillates though the reduced ``J`` (whose row of ``y`` is now
``f``'s) has real eigenvalues, and the lumped stage of the derivation is that of orders below 1.
The first step and steps across a jump, whose estimate is the rectangle rule's
``M1 (f(T) - f_n)``, are filtered with ``M1`` alone (``W = 1`` there). A scalar ``pece`` run
uses the same filter with the corrector's secant ``df/dy`` in place of ``J``
(:meth:`_Engine._secant_filter`); on a damped problem the late steps then follow the error
that reaches the user instead of the per-unit-step budget. Its gain keeps the accumulation
factor, ``6a/(a+2) B(a, 1-a)`` (capped at 10): an explicit scheme runs in the intermediate
regime (``|lam| (T - t0)^a`` of order 1, its stability bounds the step beyond), where the
errors are still partly carried and summed, and the level-``rho`` gain raised the error there
above the tolerance on loose tolerances.

Controller
----------
The estimate is measured in the scaled max norm ``max_i |est_i| / (atol_i + rtol max(|y_i|))``
(:func:`.control.error_norm`) after weighting it per unit step in the fractional sense:
``est * ((T - t0) / h)^a`` per component, so that the sum of the weighted local errors over
the ``(T - t0) / h`` steps, which the memory carries forward, follows the tolerance (this is
what makes the achieved error proportional to ``rtol``); the ratio ``(T - t0) / h`` is capped
at 1e6, so that a singularity that the steps chase (a blow-up, where ``h`` shrinks
geometrically towards the blow-up time) meets the minimum step after a bounded number of
steps instead of an ever tighter effective tolerance.

The half ``y`` of an order ``a = 1 + b`` in (1, 2), integrated as the product trapezoid of
order ``a`` ("Orders"), is a memory component whose kernel grows: the error its step leaves on
interval ``j``, ``delta_j = int_j (f - f~) ~ -f'' h_j^3 / 12``, reaches ``y(t)`` as
``delta_j (t - t_j)^b / Gamma(1 + b)``, while the step's estimate (the divided-difference term of
order ``a``, ``f[t_(n-1), t_n, T] h^(a+2) a / Gamma(a+3)``, plus the corrector's defect) is
``est_j ~ f'' h_j^(a+2) a / (2 Gamma(a+3))``: the carried error is
``c_a est_j ((t - t_j) / h_j)^b``, ``c_a = Gamma(a+3) / (6 a Gamma(a))`` (1.46 at ``a = 1.5``). At
the end of the run (``t - t_j <= span``) the errors sum to at most
``c_a span^b sum_j est_j h_j^(-b)``, a plain sum again, of the terms ``est_j (span / h_j)^b``.
So the weight is ``min(span / h, cap)^b min(S(T - t0) / h, cap)``
(:func:`.control.half_layer_law`): the controller holds each term at ``theta tol h_j / S(t_j)``
and the sum at ``c_a theta tol int dt / S``, which ``int_0^span dt / S = HALF_LEVEL /
(theta c_a)`` sets to ``HALF_LEVEL = 0.75`` tolerances. ``S ~ t^p`` with the Lagrange optimum of
the order-1 half below, now for terms ``~ f'' h^3``: on the Caputo start ``f - f0 ~ t^a``,
``f'' ~ t^(b-1)``, so ``S ~ t^((1-b)/3)``. Its first step takes the same weight (the
embedded rectangle rule's estimate ``M1 (f(T, y^P) - f0)``, ``~ h^(2a)``): its error is carried
as the later steps' (weighted by 1, as the other components' first steps, the first step's error
grew ``(span / h_1)^b``-fold to 3.6 tolerances on ``D^1.5 y = -y`` at rtol 1e-7). The half's
``v`` takes no part in the error norm: its error does not reach ``y``. For ``pi-rect`` the
estimate ``M1 (f(T) - f_n) ~ f' h^(a+1) / Gamma(a+2)`` leaves ``f' h^2 / 2`` to be carried,
``c_a = a (a + 1) / 2``, and its controller (``k = 1``) settles at ``theta = 0.8^(1/0.3) = 0.48``:
the budget takes both (with ``pece``'s, measured 2.0 tolerances, as the ratio of the two
``c_a theta`` predicts). (``(span / h)^b`` in place
of the elapsed ``((T - t0) / h)^b``: the early steps' errors are carried to the end of the run,
the farthest.) The bound is open-loop: where the solution's own mode damps the carried errors
over a long span, it over-asks (``D^1.5 y = -y`` on ``[0, 20]`` at rtol 1e-6 ends at 0.015
tolerances, 9778 steps; the trapezoid on ``v`` took 5399 for 0.30), and the elapsed time in
place of the span, which would ask less there, under-weights the start (measured 1.2-1.7
tolerances on the catalogue's ``[0, 1]``, 1.4-2.3 on the start layer of ``D^1.5 y = -2 y``).

The order-1 half ``y`` of an order 2 (``y' = v``, ``v' = f``, the trapezoid rule on ``v``) is
weighted by ``S(T - t0) / h`` instead (:func:`.control.start_layer_law`), with

    S(t) = span (t / span)^p / ((1 - p) (1 + ln 4)),    p = (2 - b) / 3.

Its memory is a plain sum: ``y(T) = y0 + int v``, so the trapezoid's local errors
``e_i ~ C(t_i) h_i^3`` (``C ~ |v''| / 12``) add up. With the weight ``S / h`` the controller holds
``e_i = c tol h_i / S(t_i)`` (``c`` the level where it settles, below), whose sum
``c tol int dt / S`` does not depend on the mesh: any ``S`` with a finite integral keeps the error
proportional to the tolerance. It takes ``h = (c tol / (C S))^(1/2)``, so
``N = (c tol)^(-1/2) int (C S)^(1/2) dt`` steps; at a fixed ``int dt / S`` (Lagrange) ``N`` is
least for ``S ~ C^(-1/3)``, where every step's local error is the same (error per step, not per
unit step). On the Caputo start ``v - v0 ~ t^b``, ``C ~ t^(b-2)``: ``S ~ t^((2-b)/3)``. The
factor sets ``int_0^span dt / S = 1 + ln 4`` (:data:`.control.START_LAYER_BUDGET`), the sum's
bound under the floored weight ``max(T - t0, span / 4) / h`` used before, whose ``S ~ t`` on the
start held the early steps to ``tol h / (span / 4)``, far below the later steps' share
(``benchmarks/bench_adaptive_targets.py --parts startup``). The unfloored ``(T - t0) / h``
diverges (``int dt / t = ln((T - t0) / h_1)``, and the ``h^(2 a)`` start makes ``h_1`` tiny).
Where ``v`` is smooth (``b = 1``, order 2) ``C`` is bounded and ``S = const`` would be the
optimum; ``p = 1/3`` is kept there for one law over ``b``.

The other order-1 components of a system that is not a plain ODE (every order 1) are
weighted by the same law: order-1 equations the user couples to fractional ones
(``y' = g(t, y, w)``, ``w`` of orders ``b < 1``), with ``b`` the smallest fractional order, and
the lower half ``v`` of an order 2 (``v' = f``, whose errors ``y = int v`` adds up), and the
user's order-1 equations beside it, with ``b = 1``; their budget is
``int_0^span dt / S = 1 / theta`` (:data:`.control.COUPLED_BUDGET`, ``theta`` the settle level
below). Their memory is the same plain sum of the trapezoid's local errors
``C h_i^3``, and ``w - w0 ~ t^b`` enters ``g``, so ``y'' ~ t^(b-1)`` and ``C ~ t^(b-2)`` on the
start, as for the order-1 half: the optimum ``S ~ C^(-1/3) ~ t^((2-b)/3)`` again. The
per-unit-step ``S = t - t0`` they had before has ``int dt / S = ln(span / h_1)``, which grows as
the ``h^(2 b)`` start shrinks the first step ``h_1`` with the tolerance: the error over the
tolerance drifted up as the tolerance fell where the errors add up (an undamped contact, or
``D^2 y = -y``), and
the late steps, whose weight ``(T - t0) / h`` is the largest, were spent where a damped
component's error stays far below the others'. The budget ``1 / theta`` sums the estimates,
each held at ``theta tol h / S``, to the tolerance; the trapezoid's estimate
``f[t_(n-1), t_n, T] h^3 / 6`` is ``h^3 f'' / 12`` (the divided difference is ``f'' / 2``), its
local error itself, so the budget sums the errors to the tolerance too and leaves no room for
the error the fractional components pass on. The order-1 halves keep the smaller
``1 + ln 4``: their ``y`` is the user's solution of an order ``1 + b`` itself, on top of the
error its ``v`` passes on.
The lower half ``v`` (order ``b``) of an order in (1, 2) is out of the norm (its ``y`` is
integrated directly, above). It kept the per-unit-step weight ``((T - t0) / h)^b`` when ``y``
was the trapezoid on ``v``, though only ``y = int v`` reaches the user: the estimate ``est_j`` of a step of ``v`` reaches ``y(t)``
as ``est_j h_j^(1-b) (t - t_j)^b (b + 1)(b + 2) / (12 b)`` (the carried kernel of "Stiff
modes", integrated once), a plain sum of terms ``~ C h_j^3`` again, whose optimal weight
``S / h`` in units of ``y``'s estimate is ``((T - t0) / h)^b`` up to a bounded factor where
``p = b`` (``b = 1/2``); its early steps hold the error that ``y`` shows later.

A step whose rejections show an
estimate that falls more slowly than ``h`` (two rejections in a row; smooth steps give
``h^2``, or ``h^(1+a)``) straddles a jump of ``f``, where the weighted estimate
``Delta f h^a ((T-t0)/h)^a`` does not fall at all: that step is controlled per step
(unweighted, ``Delta f h^a`` against the tolerance), with the rectangle-against-trapezoid
estimate ``M1 (f(T) - f_n)`` of the first step (the divided difference assumes a smooth ``f``;
across a jump it would understate the error) and a retry length for an error ``~ h^a``,
until the run has passed the shortest step seen to straddle the jump. The next step is
proposed by a PI controller (:class:`.control.PIController`, power ``k = 2`` of the
weighted estimate, ``est ~ h^(a+2)`` times ``W ~ h^(-a)``; ``1`` for ``pi-rect``; its steps
settle where the error norm is ``0.8^(k/0.3)``, 0.23 for ``k = 2``, the margin that keeps the
accumulated error of the order-1.5 start below the tolerance);
rejected steps are retaken with the shorter length (every history weight depends on the new
time, so they are recomputed; the history values ``f_j`` are not). The first step is found
by trial steps with the ``h^(2 a_min)`` start law (:func:`.control.select_first_step`).
A step below 16 ulps of ``t`` (:func:`.control.min_step`) stops the run with
``status = -1`` and a message naming the time: a blow-up or a non-integrable singularity.

History
-------
Intervals within ``min_lag = 1e-6 (t_end - t0)`` of the current time form an exact window (kernel
moments in closed form, or Gauss-Legendre: 4 points for intervals more than 32 lengths away from
``T``, where the rule's relative error is below 1e-16). Older intervals are absorbed into a sum of
exponentials (:mod:`.soe`, relative kernel error ``eps`` on ``[min_lag, t_end - t0]``):
``x^(a-1)/Gamma(a) ~ sum_l w_l e^(-lam_l x)``, so their contribution at ``T`` is ``sum_l w_l
e^(-lam_l (T - t_p)) U_l`` with moments ``U_l`` updated once per absorbed interval (Jiang, Zhang,
Zhang, Zhang 2017). The kernel's error is a defect of the equation, at most ``eps I^a[|f|]``, so
``eps`` follows the run's tolerance (:func:`.soe.run_kernel_tolerance`: a hundredth of ``min(rtol,
atol / max(1, |y0|))``, rounded down to an even power of ten, from 1e-12 to 1e-4). A step costs
``O(L)`` with ``L`` exponentials (61 at ``eps = 1e-6``, 152 at 1e-12, on a span of 1e6
``min_lag``), independent of the run's length. When steps fall far below ``min_lag`` (a blow-up, a
jump), the window would fill with intervals and each step cost ``O(window)``: once it holds more
than 4, ``min_lag`` is shortened to the span of its newest 2 and the kernel gains nodes on the
same lattice (:meth:`.SOEKernel.covering`; their moments start at zero, exact to the kernel's
tolerance since every absorbed interval lies at least the old ``min_lag`` behind). Windows of at
most 4 intervals take their moments in scalar arithmetic.

The step lattice. The moments ``U_l`` are held at the current time ``t_n``, so a step of length
``h`` needs ``e^(-lam_l h)`` (to read them at ``T``, and to move them to ``T`` when the step is
accepted) and, once its interval is absorbed, ``int_0^h e^(-lam_l (h - u)) (1 - u/h, u/h) du``
(:func:`.soe.absorb_factors`): functions of ``lam_l h`` only. The steps lie on one lattice ``h_j =
e^(j q)``, ``q = du_0 / 8`` with ``du_0`` the lattice step of a 1e-12 kernel
(:func:`.soe.soe_lattice_step`), whatever the run's kernel, and the kernel's nodes on every
``s``-th point of it, ``lam_l = e^(l s q)``, ``s = floor(du(eps) / q)`` (8 at ``eps = 1e-12``, 14
at 1e-6: the kernel's step at most its tolerance's, :func:`.soe.soe_nodes`), so the products
``lam_l h_j`` are ``e^((s l + j) q)``: every factor a step needs is a slice of one table of
``e^(-z)``, ``phi1(z)``, ``phi2(z)`` over ``z = e^(K q)``, ``K = s l + j``
(:class:`.LatticeTable`, filled by whole blocks and shared by the runs of a process, whose values
depend on ``K`` only), read by this loop (cached per ``j``) and by the compiled loops alike. The
controller's proposal is therefore rounded to the nearest lattice step (a change of at most
``e^(q/2) - 1``, 2 %, which the next proposal corrects); landing steps (``t_eval``, ``t_end``) and
event re-takes are off the lattice and compute their factors. A lattice step moves the moments by
exactly ``h_j``, so they are held at the exact sum of the steps: the engine keeps that time as
``t_n`` plus an offset (``clock``, a double-double), and the step's end is the sum plus ``h_j``
rounded (:func:`.adaptive_small.clock_step`). The nodes then stay within half an ulp of the
moments' time however many steps are summed, and every step, however short against ``t`` (``t0``
far from 0, a long run, a fine contact), takes the lattice's factors. A re-taken (rejected or
shortened) step recomputes only what depends on its end time: the window's moments and a
product with the factors of its length. One-component ``pece`` and ``pi-rect`` runs take
their steps in float arithmetic (:meth:`_Engine._attempt_scalar`, the same rules), numpy
only for the sum over the exponentials; so do ``pece`` systems of a few components (at most
``_SMALL_SYSTEM``, per component: :meth:`_Engine._attempt_small`), such as a rebound's contact
phase or the reduction of an order in (1, 2), while the window holds at most 4 intervals (or
every order is 1). The ``pece`` corrector starts from the trapezoid rule with ``f(T)``
extrapolated linearly, ``f_n + (f_n - f_(n-1)) h/h'``, instead of ``f_n`` (which the first step
and steps across a jump keep; one-component runs of order 1 keep it too), on every path (scalar,
small system, arrays): the corrections converge to the same trapezoid value (P (EC)^m E stops
once the next correction would move ``y`` by less than a tenth of the tolerance), and a start
off by ``O(h^2 f'')`` instead of ``O(h f')`` leaves fewer corrections to make.

Events and output times
-----------------------
Steps land exactly on ``t_eval`` times and ``t_end``. Events are detected on the accepted
grid values and located by Brent's method on the step re-taken with its shortened length:
the state at ``t_n + s`` is the scheme's own step of length ``s``, never an interpolant.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence
from typing import Any, NamedTuple

import numpy as np
import numpy.typing as npt

from .control import (
    COUPLED_BUDGET,
    EPUS_CAP,
    MAX_CORRECTIONS,
    PIController,
    error_norm,
    estimate_constant,
    first_step_guess,
    first_step_guess_floats,
    half_layer_law,
    min_step,
    select_first_step,
    start_layer_law,
    unit_step_weight,
    validate_tolerances,
)
from .drive import start_value
from .events import EventSpec, find_crossings, locate_in_step, prepare_events, record_events
from .history.lattice_table import LatticeTable, shared_rows, shared_table
from .history.soe import (
    SOEKernel,
    absorb_factors,
    run_kernel_tolerance,
    soe_lattice_step,
    soe_nodes,
    soe_weights,
)
from .kernels import adaptive_scalar as _scalar_kernels
from .kernels import adaptive_small as _small_kernels
from .kernels.adaptive_small import (
    EVENT_COMPONENT,
    LATTICE_SLACK,
    capped_lattice_step,
    clock_step,
    closed_moments,
    closed_moments_at,
    on_lattice,
)
from .newton import NewtonStats, numerical_jacobian
from .problem import CHECKED_FUN, CaputoProblem, check_fun_output, checked_rhs, unchecked
from .result import FodeResult
from .schemes.interval import PreviousInterval
from .schemes.pece import pece_error, pece_stage
from .schemes.pi_rect import rectangle_error
from .schemes.pi_trap import trapezoid_error, trapezoid_stage
from .tolerances import check_adaptive_span
from .weights import interval_moments

__all__ = ["ADAPTIVE_METHODS", "DEFAULT_RTOL", "DEFAULT_ATOL", "adaptive_requested", "solve_adaptive"]

ADAPTIVE_METHODS = ("pece", "pi-trap", "pi-rect")
UNIFORM_ONLY = ("flmm-trap", "flmm-bdf2")
#: defaults of ``fode.solve`` without ``h``/``n_steps``
DEFAULT_RTOL = 1e-6
DEFAULT_ATOL = 1e-9

_GL4_X, _GL4_W = np.polynomial.legendre.leggauss(4)
_GL4_X = 0.5 * (_GL4_X + 1.0)
_GL4_W = 0.5 * _GL4_W
_GL4_W1 = _GL4_W * (1.0 - _GL4_X)
_FAR = 32.0
#: most intervals in the exact window before ``min_lag`` is shortened (module docstring, "History")
_WINDOW_MAX = _scalar_kernels.WINDOW_MAX
#: the columns of the halves' v where there are none (read only)
_NO_COLUMNS = np.empty(0, dtype=np.intp)
_NO_COLUMNS.setflags(write=False)
#: pece systems of at most this many components take their steps in float arithmetic
_SMALL_SYSTEM = 8
#: windows of at most this many older intervals take their moments in scalar arithmetic
_SCALAR_WINDOW = 4
#: the error, in units of the tolerance, at which the stiff regime's steps are held (module
#: docstring, "Stiff modes")
_STIFF_LEVEL = 1.5
#: largest accumulation factor B(a, 1-a) of pece's secant filter (module docstring, "Stiff modes")
_ACCUMULATION_CAP = 10.0
#: steps are drawn from the lattice exp(j du / _LATTICE_SPLIT), du the lattice step of a kernel
#: of relative error _LATTICE_TOL, whatever the run's kernel (module docstring, "History")
_LATTICE_SPLIT = 8
_LATTICE_TOL = 1e-12
#: most lattice steps whose SOE factors are kept
_FACTOR_CACHE = 2048
#: the lattice index of an interval that is not a lattice step
_OFF_LATTICE = np.iinfo(np.int64).min


def _not_smooth(streak: list[tuple[float, float]]) -> bool:
    """Whether two rejections in a row of one step show a weighted estimate that falls more
    slowly than ``h`` as the step shrinks (a smooth step: ``h^2``, or ``h^(1+a)`` where the
    corrector's defect dominates): ``f`` jumps inside the step, where the weighted estimate
    ``~ Delta f h^a min((T - t0)/h, cap)^a`` falls like ``h^0`` or ``h^a``."""
    if len(streak) < 2:
        return False
    (h1, e1), (h2, e2) = streak[-2], streak[-1]
    if not (math.isfinite(e1) and math.isfinite(e2) and e2 > 0 and h2 < h1):
        return False
    return math.log(e1 / e2) / math.log(h1 / h2) < 1.0


def adaptive_requested(
    method: str,
    h: float | None,
    n_steps: int | None,
    rtol: float | None,
    atol: npt.ArrayLike | None,
    first_step: float | None,
    max_step: float | None,
    t_eval: npt.ArrayLike | None,
) -> bool:
    """Whether ``fode.solve`` runs adaptively; ValueError for contradictory arguments."""
    uniform = h is not None or n_steps is not None
    tol_given = rtol is not None or atol is not None
    adaptive_only = [name for name, v in (("first_step", first_step), ("t_eval", t_eval)) if v is not None]
    if max_step is not None and max_step != math.inf:
        adaptive_only.append("max_step")
    if uniform and tol_given:
        raise ValueError(
            "give either a uniform grid (h or n_steps) or tolerances (rtol/atol), not both: "
            "h/n_steps fix the steps, rtol/atol ask for error-controlled steps"
        )
    if uniform and adaptive_only:
        raise ValueError(f"{', '.join(adaptive_only)} apply to adaptive runs only (without h or n_steps)")
    if method in UNIFORM_ONLY:
        if tol_given or adaptive_only:
            what = ", ".join((["rtol/atol"] if tol_given else []) + adaptive_only)
            raise ValueError(
                f"method {method!r} takes no {what}: the FLMMs are convolution quadratures, whose weights "
                f"exist on uniform grids only; give h or n_steps, or use an adaptive method "
                f"({', '.join(ADAPTIVE_METHODS)})"
            )
        return False
    return not uniform


# ----------------------------------------------------------------------------- weights ---
def _moments(
    far: np.ndarray, near: np.ndarray, length: np.ndarray, a: float, gamma_a: float
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`interval_moments`, with 4-point Gauss-Legendre on intervals far from ``T``
    (``near >= 32 length``: the integrand's singularity lies 64 half-lengths away, so the rule's
    error is below ``130^-8``); for the long windows of ``history="direct"``."""
    m0 = np.empty(far.shape)
    m1 = np.empty(far.shape)
    vf = near >= _FAR * length
    if np.any(vf):
        L = length[vf]
        u = near[vf][:, None] + L[:, None] * _GL4_X[None, :]
        ua = u ** (a - 1.0)
        m0[vf] = L * (ua @ _GL4_W) / gamma_a
        m1[vf] = L * (ua @ _GL4_W1) / gamma_a
    rest = ~vf
    if np.any(rest):
        m0[rest], m1[rest] = interval_moments(far[rest], near[rest], a)
    return m0, m1


_GL16_X, _GL16_W = np.polynomial.legendre.leggauss(16)
_GL16 = [
    (0.5 * (x + 1.0), 0.5 * w, 0.5 * w * (1.0 - 0.5 * (x + 1.0)))
    for x, w in zip(_GL16_X, _GL16_W, strict=True)
]
_GL4 = list(zip(_GL4_X.tolist(), _GL4_W.tolist(), _GL4_W1.tolist(), strict=True))
#: intervals nearer to ``T`` than this many of their lengths take the closed forms (:func:`_moment_pair`)
_CLOSED = 4.0


def _moment_pair(near: float, length: float, a: float, ga: float) -> tuple[float, float]:
    """The kernel moments ``m0 = int u^(a-1) du / Gamma(a)`` and
    ``m1 = int u^(a-1) (far - u) / length du / Gamma(a)`` over ``u`` in ``[near, far]``,
    ``far = near + length``, of one interval in scalar arithmetic (for the short windows of most
    steps, where array calls would cost more than the arithmetic). Next to ``T``
    (``near < 4 length``) the closed forms, written with ``expm1``/``log1p`` so that
    ``far^b - near^b = near^b expm1(b log1p(length/near))`` keeps its digits (relative error
    below 1e-14 for every order, against mpmath); 16-point Gauss-Legendre up to 32 lengths
    away, 4 points beyond."""
    if near < _CLOSED * length:
        return closed_moments(near, length, a, ga)  # (the compiled loop's source too)
    rule = _GL4 if near >= _FAR * length else _GL16
    s0 = s1 = 0.0
    am1 = a - 1.0
    for x, w, w1 in rule:
        ua = (near + length * x) ** am1
        s0 += w * ua
        s1 += w1 * ua
    # (as Python floats, the same values: the 16-point rule's numpy scalars would pass on into the
    # float paths' state, whose arithmetic they slow for the rest of the run)
    return float(length * s0 / ga), float(length * s1 / ga)


def _trapezoid_weights(k: int, m0: Any, m1: Any, m0_new: float, m1_new: float, rect: bool) -> Any:
    """The weights of a window's ``k + 1`` nodes from its intervals' moments ``m0``, ``m1``: the
    product-trapezoid rule (each interval's ``m0 - m1`` on its left node, ``m1`` on its right;
    ``rect``: the rectangle rule, ``m0`` on the left), the new interval's ``m0_new``, ``m1_new``
    last (its ``f(T)`` term left out). Lists of floats (a short window) give a list, arrays an
    array."""
    if isinstance(m0, list):
        weights = []
        m1_prev = 0.0
        for i in range(k):
            weights.append(m0[i] if rect else m0[i] - m1[i] + m1_prev)
            m1_prev = m1[i]
        weights.append(0.0 if rect else m0_new - m1_new + m1_prev)
        return weights
    w = np.empty(k + 1)
    if rect:
        w[:k] = m0
        w[k] = 0.0
    else:
        w[:k] = m0 - m1
        w[1:k] += m1[:-1]
        w[k] = m0_new - m1_new + m1[-1]
    return w


def _window_weights(
    k: int, a: float, ga: float, m0_new: float, m1_new: float, rect: bool, window: tuple
) -> np.ndarray:
    """The weights of the window's ``k + 1`` nodes for order ``a`` (:func:`_trapezoid_weights`).
    ``window``: the intervals' ``(near, length)`` as lists for a short window
    (``k <= _SCALAR_WINDOW``, scalar arithmetic by :func:`_moment_pair`), else
    ``(far, near, length)`` arrays for :func:`_moments`."""
    if k <= _SCALAR_WINDOW:
        near_list, length_list = window
        pairs = [_moment_pair(near_list[i], length_list[i], a, ga) for i in range(k)]
        m0s, m1s = [m0 for m0, _ in pairs], [m1 for _, m1 in pairs]
        return np.array(_trapezoid_weights(k, m0s, m1s, m0_new, m1_new, rect))
    far, near, length = window
    m0, m1 = _moments(far, near, length, a, ga)
    return _trapezoid_weights(k, m0, m1, m0_new, m1_new, rect)


def _half_last_interval(
    near: float,
    length: float,
    ap: float,
    gap: float,
    m0_new: float,
    m1_new: float,
    rect: bool,
    near_pow: float | None = None,
) -> list[float]:
    """:func:`_half_window_weights` of the usual window, the last interval alone (``k = 1``,
    ``near`` its distance from ``T``): it ends at ``t_n``, where its moments are the closed forms
    at ``near = 0``; the same floats as the general branch's, in fewer operations. ``near_pow``
    is ``near^ap`` where the caller has it (a step's ``h^ap``: one power less)."""
    if near < _CLOSED * length:
        m0t, m1t = (
            closed_moments(near, length, ap, gap)
            if near_pow is None
            else closed_moments_at(near, near_pow, length, ap, gap)
        )
    else:
        m0t, m1t = _moment_pair(near, length, ap, gap)
    la = length**ap / gap  # (closed_moments at near = 0)
    d0, d1 = m0t - la / ap, m1t - la / (ap * (ap + 1.0))
    return [d0, 0.0] if rect else [d0 - d1 + 0.0, m0_new - m1_new + d1]


def _half_window_weights(
    k: int,
    ap: float,
    gap: float,
    m0_new: float,
    m1_new: float,
    rect: bool,
    window: tuple,
    window_now: tuple | None,
) -> list[float] | np.ndarray:
    """The weights of the window's ``k + 1`` nodes in the step of a half ``y`` of order
    ``ap = 1 + b`` in (1, 2) (module docstring, "Orders"): the product trapezoid of order ``ap``
    over each interval at ``T`` minus the same at ``t_n``, ``I^ap[f~](T) - I^ap[f~](t_n)`` on the
    window, i.e. :func:`_trapezoid_weights` of the differences ``d0``, ``d1`` of the moments at
    ``T`` and at ``t_n`` (the new interval's ``m0_new - m1_new`` last, 0 for ``rect``).
    ``window`` as for :func:`_window_weights` (seen from ``T``), ``window_now`` the same seen
    from ``t_n`` (not read for the usual window of one interval, :func:`_half_last_interval`)."""
    if k == 1:
        return _half_last_interval(window[0][0], window[1][0], ap, gap, m0_new, m1_new, rect)
    assert window_now is not None  # (read for every other window)
    if k <= _SCALAR_WINDOW:
        (near_list, length_list), (now_list, _) = window, window_now
        d0s, d1s = [], []
        for i in range(k):
            ni, li, nn = near_list[i], length_list[i], now_list[i]
            m0t, m1t = closed_moments(ni, li, ap, gap) if ni < _CLOSED * li else _moment_pair(ni, li, ap, gap)
            m0n, m1n = closed_moments(nn, li, ap, gap) if nn < _CLOSED * li else _moment_pair(nn, li, ap, gap)
            d0s.append(m0t - m0n)
            d1s.append(m1t - m1n)
        return _trapezoid_weights(k, d0s, d1s, m0_new, m1_new, rect)
    (far, near, length), (far_n, near_n, _) = window, window_now
    m0t, m1t = _moments(far, near, length, ap, gap)
    m0n, m1n = _moments(far_n, near_n, length, ap, gap)
    return _trapezoid_weights(k, m0t - m0n, m1t - m1n, m0_new, m1_new, rect)


# -------------------------------------------------------------------- reduced system ---
#: most :func:`_reduction` results kept (one per tuple of orders)
_REDUCTIONS = 64


@functools.lru_cache(maxsize=_REDUCTIONS)
def _reduction(
    orders: tuple[float, ...],
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, tuple[float, ...], tuple[int, ...]]:
    """What :class:`_Reduced` derives from the user's ``orders`` alone: ``high`` (the components
    of an order in (1, 2]), ``direct`` (per component of ``high``: its half ``y`` integrated
    directly, order < 2), ``trap_half`` and ``trap_v`` (the halves of order 2, ``y' = v`` with the
    trapezoid on ``v``, and their ``v`` columns), the reduced orders (those in (1, 2] become 1,
    then one ``a - 1`` per component of ``high``), and the reduced orders and ``high`` as tuples
    (the keys of :func:`_order_setup`). Cached (read-only arrays): the runs of a process with the
    same orders share them."""
    a = np.array(orders, dtype=float)
    n = a.size
    high = np.flatnonzero(a > 1.0)
    direct = a[high] < 2.0
    trap_half = high[~direct]
    trap_v = n + np.flatnonzero(~direct)
    alpha = np.concatenate([np.where(a > 1.0, 1.0, a), a[high] - 1.0])
    for arr in (high, direct, trap_half, trap_v, alpha):
        arr.flags.writeable = False
    return high, direct, trap_half, trap_v, alpha, tuple(alpha.tolist()), tuple(high.tolist())


class _Reduced:
    """The system with every order in (0, 1]: components of order in (1, 2] split into
    ``y' = v`` and ``D^(a-1) v = f``. The reduced right-hand side of a half ``y`` of an order in
    (1, 2) is ``f`` itself, the ``f`` of its ``v`` (``direct``; the engine integrates it as the
    product trapezoid of order ``1 + b``, module docstring "Orders"); that of an order 2 is
    ``v``."""

    def __init__(self, prob: CaputoProblem, jac: Callable | None):
        n = prob.n
        self.n = n
        #: the user's orders as a tuple (the key of :func:`_reduction`)
        self.orders = tuple(prob.alpha.tolist())
        (self.high, self.direct, self.trap_half, self.trap_v, self.alpha, self.alpha_key, self.high_key) = (
            _reduction(self.orders)
        )
        m = n + self.high.size
        self.m = m
        z0 = np.empty(m)
        z0[:n] = prob.y0[0]
        if self.high.size:
            z0[n:] = prob.y0[1][self.high]
        self.z0 = z0
        # fode.solve passes a checked rhs (a float array of shape (n,) at every evaluation)
        self.user_fun = prob.fun if hasattr(prob.fun, CHECKED_FUN) else checked_rhs(prob.fun, n)
        self.user_jac = jac

    def fun(self, t: float, z: np.ndarray) -> np.ndarray:
        if not self.high.size:
            return self.user_fun(t, z.copy())
        f = self.user_fun(t, z[: self.n].copy())
        return self.lift(f, z)

    def lift(self, f: np.ndarray, z: np.ndarray) -> np.ndarray:
        """The reduced right-hand side from the user's ``f`` at the state ``z``."""
        if not self.high.size:
            return f
        out = np.empty(self.m)
        out[: self.n] = f
        out[self.trap_half] = z[self.trap_v]
        out[self.n :] = f[self.high]
        return out

    def jac(self, t: float, z: np.ndarray) -> np.ndarray:
        user_jac = self.user_jac
        assert user_jac is not None  # _Engine calls this method only when the user gave jac
        J = np.atleast_2d(np.asarray(user_jac(t, z[: self.n].copy()), dtype=float))
        if J.shape != (self.n, self.n):
            raise ValueError(f"jac(t, y) must return an array of shape ({self.n}, {self.n}), got {J.shape}")
        if not self.high.size:
            return J
        n = self.n
        out = np.zeros((self.m, self.m))
        out[:n, :n] = J
        out[self.trap_half, :] = 0.0
        out[self.trap_half, self.trap_v] = 1.0
        out[n:, :n] = J[self.high]
        return out


class _Step:
    """One attempted step (not committed); ``j`` its index on the step lattice (None off it).
    ``f`` and ``est`` are floats on the scalar path (:meth:`_Engine._attempt_scalar`); ``lists``
    holds ``y``, ``f`` and the tolerance scales ``atol + rtol |y|`` as lists of floats on the
    small-system path (:meth:`_Engine._attempt_small`; ``y`` and ``f`` alone on the scalar path),
    whose ``y`` array is made from them when first read (most steps never read it)."""

    __slots__ = ("T", "h", "_y", "f", "est", "ok", "j", "err", "lists")

    def __init__(
        self,
        T: float,
        h: float,
        y: np.ndarray | None,
        f: Any,
        est: Any,
        ok: bool,
        j: int | None,
        err: float | None = None,
        lists: tuple[list, list, list] | None = None,
    ) -> None:
        self.T, self.h, self._y, self.f, self.est, self.ok, self.j = T, h, y, f, est, ok, j
        self.err = err  # the error norm, where the attempt computed it
        self.lists = lists

    @property
    def y(self) -> np.ndarray:
        y = self._y
        if y is None:
            assert self.lists is not None  # (a step without y has its lists)
            y = self._y = np.array(self.lists[0])
        return y


# ---------------------------------------------------------------------------- engine ---
def _scales_positive(scale: list[float], kept: Sequence[int] | None) -> bool:
    """Whether every tolerance scale ``atol_i + rtol |y_i|`` of the error norm is positive (the
    float path's condition): those of the components ``kept`` (None: all; the v of a half, out of
    the norm, is not asked)."""
    return min(scale if kept is None else [scale[i] for i in kept]) > 0.0


def _as_list(value: np.ndarray | float, m: int) -> list[float]:
    """``value`` (a float or an array of one value or ``m``) as a list of ``m`` floats."""
    if isinstance(value, np.ndarray) and value.shape == (m,) and value.dtype == float:
        return value.tolist()
    return np.broadcast_to(np.asarray(value, dtype=float), (m,)).tolist()


class _OrderSetup(NamedTuple):
    """The parts of an :class:`_Engine` that depend only on the reduced system's orders, the
    span and the SOE history's lags and tolerance (:func:`_order_setup`). Its arrays are read-only
    (the runs that share it only read them; the kernel's nodes ``lam`` excepted, which the
    compiled loops are handed as they are)."""

    one: np.ndarray
    groups: tuple[tuple[float, Any, float, float], ...]
    #: the halves of the orders 1 + b in (1, 2) (``_Engine``, "Orders"): (component, group of b,
    #: column of v); their components, the mask of the norm (False at their v), b, and per group
    #: (1 + b, Gamma(1 + b), Gamma(2 + b), Gamma(3 + b)) where a half reads it
    halves: tuple[tuple[int, int, int], ...]
    half_index: np.ndarray
    norm_mask: np.ndarray
    half_b: np.ndarray
    half_orders: tuple[tuple[float, float, float, float] | None, ...]
    #: their weight's law (:func:`.control.half_layer_law`)
    half_coef: np.ndarray
    half_power: np.ndarray
    whole_group: int | None
    one_mask: np.ndarray | None
    gamma_a: tuple[float, ...]
    q: np.ndarray | float
    q_pow: np.ndarray | float
    a_single: float | None
    stiff_gain: np.ndarray
    secant_gain: np.ndarray
    floored: np.ndarray
    start_coef: np.ndarray
    start_power: np.ndarray
    lattice_q: float | None
    lattice_split: int
    min_lag: float
    kernel: SOEKernel | None
    soe_w: tuple[np.ndarray, ...]
    #: the small-system path's per-component values (:meth:`_Engine._attempt_small`), as tuples:
    #: the group (-1: order 1), q, the start law (coef, p) or None, whether it is the v of a half
    #: (dropped from the norm), and a half's (group of b, coef, p, b) or None (its v0 is the run's)
    small: tuple[tuple, tuple, tuple, tuple, tuple]
    #: the v columns of the halves (out of the norm), the components the norm keeps (None
    #: without a half), per group whether a component other than a half's v reads its rule,
    #: and the lattice indices of the steps min_lag and span (None off the SOE history)
    half_v: np.ndarray
    small_kept: tuple[int, ...] | None
    small_needed: tuple[bool, ...]
    cover: tuple[int, int] | None


#: most :class:`_OrderSetup` kept (one per key of :func:`_order_setup`, least recently used dropped)
_ORDER_SETUPS = 64


@functools.lru_cache(maxsize=_ORDER_SETUPS)
def _order_setup(
    alpha: tuple[float, ...],
    high: tuple[int, ...],
    n: int,
    span: float,
    min_lag: float | None,
    soe_tol: float,
    soe: bool,
    constants: tuple[float, ...],
) -> _OrderSetup:
    """What an engine's run needs of its orders (the reduced system's ``alpha``, the components
    ``high`` of the user's ``n`` that have an order in (1, 2]), of the span and of the SOE history
    (``soe``: exponential sums, else direct sums; ``min_lag`` None for ``1e-6 span``, ``soe_tol``):
    the order groups, the estimate's constant and the filters' gains, the start-layer law of the
    order-1 components ("Controller"), the step lattice and the SOE kernel with its weights.
    ``constants`` are the module's ``(_STIFF_LEVEL, _ACCUMULATION_CAP, _LATTICE_SPLIT,
    _LATTICE_TOL, COUPLED_BUDGET)``, which these values depend on (part of the key). Cached: the runs of a
    process with the same key share one (:data:`_ORDER_SETUPS` at most)."""
    stiff_level, accumulation_cap, lattice_split, lattice_tol, coupled_budget = constants
    a_arr = np.array(alpha, dtype=float)
    m = a_arr.size
    high_arr = np.array(high, dtype=np.intp)
    one = np.flatnonzero(a_arr >= 1.0)
    frac = np.flatnonzero(a_arr < 1.0)
    # one group per fractional order: (a, component indices, Gamma(a+1), Gamma(a+2)); a group
    # that holds every component is indexed by a slice (no gather/scatter per step)
    groups: list[tuple[float, Any, float, float]] = []
    for a in np.unique(a_arr[frac]):
        idx: Any = frac[a_arr[frac] == a]
        if idx.size == m:
            idx = slice(None)
        groups.append((float(a), idx, math.gamma(a + 1.0), math.gamma(a + 2.0)))
    whole_group = 0 if len(groups) == 1 and not one.size else None
    # one fractional order beside order-1 components: masks instead of index sets
    one_mask = a_arr >= 1.0 if len(groups) == 1 and one.size else None
    gamma_a = tuple(math.gamma(a) for a, *_ in groups)
    # the halves y of the orders 1 + b in (1, 2): those whose v (column n + k) has an order b < 1
    group_of = np.full(m, -1)
    for g, (_, idx, *_) in enumerate(groups):
        group_of[idx] = g
    halves = tuple(
        (int(c), int(group_of[n + k]), n + k) for k, c in enumerate(high_arr.tolist()) if a_arr[n + k] < 1.0
    )
    half_index = np.array([c for c, *_ in halves], dtype=np.intp)
    norm_mask = np.ones(m, dtype=bool)
    norm_mask[[v for *_, v in halves]] = False
    half_b = np.array([groups[g][0] for _, g, _ in halves])
    half_orders: list[tuple[float, float, float, float] | None] = [None] * len(groups)
    for _, g, _ in halves:
        ap = 1.0 + groups[g][0]
        half_orders[g] = (ap, math.gamma(ap), math.gamma(ap + 1.0), math.gamma(ap + 2.0))
    laws = [half_layer_law(float(b), span) for b in half_b]
    half_coef = np.array([coef for coef, _ in laws])
    half_power = np.array([pw for _, pw in laws])
    # est = f[t_(n-1), t_n, T] * h^(a+2) * q_a, q_a = a / Gamma(a+3) (a = 1 + b for a half)
    order = a_arr.copy()
    order[half_index] = 1.0 + half_b
    q: np.ndarray | float = estimate_constant(order)
    q_pow: np.ndarray | float = order + 2.0
    # one order for every component: the per-component factors as Python floats
    a_single = float(a_arr[0]) if np.all(a_arr == a_arr[0]) else None
    if a_single is not None:
        q, q_pow = float(q[0]), float(q_pow[0])  # type: ignore[index]
    # gains of the filters on the divided-difference estimate (module docstring, "Stiff
    # modes"): pi-trap's stiff limit is theta / _STIFF_LEVEL of the error, theta the level
    # where the controller (k = 2) settles; pece's secant filter keeps the accumulation factor
    theta = PIController(2.0).settle_level
    stiff_gain = 6.0 * a_arr / (a_arr + 2.0) * (stiff_level / theta)
    accumulation = np.minimum(np.pi / np.sin(np.pi * np.minimum(a_arr, 0.99)), accumulation_cap)
    secant_gain = 6.0 * a_arr / (a_arr + 2.0) * accumulation
    # the components weighted by S(T - t0) / h, S = coef t^p ("Controller"): the order-1 halves
    # y of the orders 2 (y' = v; b = 1 the order of v), then, unless every order is
    # 1, the other order-1 components (the user's, and the v of an order 2; b the smallest
    # fractional order, 1 without one)
    frac_orders = a_arr[a_arr < 1.0]
    other_one = a_arr >= 1.0
    other_one[high_arr] = False
    plain_ode = not frac_orders.size and not high_arr.size
    coupled = np.empty(0, dtype=np.intp) if plain_ode else np.flatnonzero(other_one)
    trap = [k for k in range(high_arr.size) if a_arr[n + k] >= 1.0]  # (the halves of an order 2)
    trap_coef, trap_power = start_layer_law(a_arr[[n + k for k in trap]], span)
    one_coef, one_power = start_layer_law(
        np.full(coupled.size, np.min(frac_orders) if frac_orders.size else 1.0), span, coupled_budget
    )
    floored = np.concatenate([high_arr[trap], coupled])
    start_coef = np.concatenate([trap_coef, one_coef])
    start_power = np.concatenate([trap_power, one_power])
    # the step lattice h_j = exp(j q), q = du / _LATTICE_SPLIT for du of a _LATTICE_TOL kernel, the
    # same for every kernel; the kernel's nodes on every split-th lattice point, split q at most
    # the step of a soe_tol kernel (module docstring, "History")
    lattice_q = soe_lattice_step(lattice_tol) / lattice_split if groups else None
    split = int(lattice_split)
    if lattice_q is not None:
        split = max(1, math.floor(soe_lattice_step(soe_tol) / lattice_q))
    kernel = None
    soe_w: tuple[np.ndarray, ...] = ()
    lag = math.nan
    if soe and groups:
        assert lattice_q is not None
        lag = 1e-6 * span if min_lag is None else min_lag
        kernel = soe_nodes(lag, span * (1.0 + 1e-12) + lag, soe_tol, du=split * lattice_q)
        soe_w = tuple(soe_weights(kernel, a) for a, *_ in groups)
    # the small-system path's lists (_Engine, "a pece system of a few components")
    small_group = [-1] * m
    for g, (_, idx, *_) in enumerate(groups):
        for c in np.arange(m)[idx].tolist():
            small_group[c] = g
    law: list[tuple[float, float] | None] = [None] * m
    for c, coef, power in zip(floored.tolist(), start_coef.tolist(), start_power.tolist(), strict=True):
        law[c] = (coef, power)
    dropped = [False] * m
    half_parts: list[tuple[int, float, float, float] | None] = [None] * m
    for (c, g, vcol), coef, power, b in zip(
        halves, half_coef.tolist(), half_power.tolist(), half_b.tolist(), strict=True
    ):
        half_parts[c] = (g, coef, power, b)
        dropped[vcol] = True
    q_list = [q] * m if isinstance(q, float) else q.tolist()
    small = (tuple(small_group), tuple(q_list), tuple(law), tuple(dropped), tuple(half_parts))
    half_v = np.flatnonzero(~norm_mask) if halves else _NO_COLUMNS
    small_kept = tuple(c for c in range(m) if not dropped[c]) if halves else None
    small_needed = tuple(
        any(gc == g and not dropped[c] for c, gc in enumerate(small_group)) for g in range(len(groups))
    )
    cover = None
    if kernel is not None:
        assert lattice_q is not None
        cover = (round(math.log(lag) / lattice_q), round(math.log(span) / lattice_q))
    shared = [one, one_mask, q, q_pow, stiff_gain, secant_gain, floored, start_coef, start_power, *soe_w]
    shared += [half_index, norm_mask, half_b, half_coef, half_power, half_v]
    shared += [idx for _, idx, *_ in groups]
    for arr in shared:
        if isinstance(arr, np.ndarray):
            arr.flags.writeable = False
    return _OrderSetup(
        one,
        tuple(groups),
        halves,
        half_index,
        norm_mask,
        half_b,
        tuple(half_orders),
        half_coef,
        half_power,
        whole_group,
        one_mask,
        gamma_a,
        q,
        q_pow,
        a_single,
        stiff_gain,
        secant_gain,
        floored,
        start_coef,
        start_power,
        lattice_q,
        split,
        lag,
        kernel,
        soe_w,
        small,
        half_v,
        small_kept,
        small_needed,
        cover,
    )


#: the attribute of a ``fun`` that holds its float twin: ``twin(t, y_0, ..., y_(m-1))`` returns the
#: ``m`` floats of ``fun(t, y)`` by the same float operations (the rebound's laws,
#: :mod:`fode.contact.rebound`); the unrolled path (:func:`_unrolled_small`) calls it in place of
#: ``fun``, without the arrays in and out
FLOAT_TWIN = "_fode_float_twin"


@functools.cache
def _unrolled_small(kinds: tuple[Any, ...], twin: bool = False) -> Callable[..., _Step]:
    """:meth:`_Engine._attempt_small`'s usual step of a ``pece`` system of order-1 components
    and at most one fractional group (a rebound's contact phase ``(z, zdot, w)``, orders
    ``(1, 1, 1 - a)``; the contact system): the step from node ``n > 0`` with the weights per unit
    step, the window the last interval alone and the SOE moments, in the same float operations
    in the same order, its per-component loops written out for ``kinds`` (per component:
    ``("o",)`` an order-1 component weighted ``(T - t0) / h``, ``("l", i)`` one weighted by the
    start law ``i`` (``S(T - t0) / h``, "Controller"), ``("g",)`` one of the group), generated
    once per ``kinds``. The function takes the engine, ``T``, ``j``, ``h``, the node's state
    (:meth:`_Engine._small_state`) and the run's constants (:meth:`_Engine._unrolled_constants`);
    ``twin``: ``fun``'s float twin (:data:`FLOAT_TWIN`) is called in place of ``fun``. Its
    attribute ``quiet`` is the loop over the quiet steps of these ``kinds``, each step these same
    lines (:func:`_quiet_source`)."""
    m = len(kinds)
    group = any(k[0] == "g" for k in kinds)
    laws = sorted({k[1] for k in kinds if k[0] == "l"})
    C = range(m)

    def each(fmt: str, sep: str = ", ") -> str:
        return sep.join(fmt.format(c=c) for c in C)

    law_names = "".join(f" lc{i}, lp{i}," for i in laws)  # (each start law's (coef, p))

    head = [
        "    yn, fn, fprev, hprev, scale = state",
        f"    {each('y{c}')}, = yn",
        f"    {each('f{c}')}, = fn",
        f"    {each('p{c}')}, = fprev",
        f"    {each('s{c}')}, = scale",
        f"    a, a1, aga, gam1, gam2, gam, {each('z{c}')}, {each('at{c}')}, {each('q{c}')},{law_names} = consts",
    ]
    # the step from y_n, f_n, f_(n-1) (y{c}, f{c}, p{c}), the scales s{c}, T, j, h and h_(n-1)
    # (hprev) to y{c}, f(T, y) (g{c}), the estimate e{c}, the new scales sn{c}, the norm err (not
    # yet capped), ys, fs and ok
    src = [
        "    half = 0.5 * h",
        "    r = h / hprev",
        "    elapsed = T - self.t0",
        # (min(x, cap) as its comparison: x unless cap < x, a NaN kept)
        "    ratio = elapsed / h",
        "    if EPUS_CAP < ratio:",
        "        ratio = EPUS_CAP",
    ]
    for i in laws:
        src += [
            f"    law{i} = lc{i} * elapsed ** lp{i} / h",
            f"    if EPUS_CAP < law{i}:",
            f"        law{i} = EPUS_CAP",
        ]
    if group:  # (the window's interval: closed_moments at near = h, its h^a the step's)
        src += [
            "    ha = h ** a",
            "    m1_new = ha / gam2",
            "    if h < CLOSED * hprev:",
            "        l1 = log1p(hprev / h)",
            "        d0 = ha * expm1(a * l1)",
            "        d1 = h * ha * expm1(a1 * l1)",
            "        m0i, m1i = d0 / aga, ((h + hprev) * d0 / a - d1 / a1) / (hprev * gam)",
            "    else:",
            "        m0i, m1i = moment_pair(h, hprev, a, gam)",
            "    w_old = m0i - m1i + 0.0",
            "    w_new = ha / gam1 - m1_new + m1i",
            "    fac = self._factor_cache.get(j)",
            "    if fac is None:",
            "        fac = self._factors(j, h, absorb=False)",
            "    soe = fac[2][0].dot(self.U).tolist()",  # (as @: one gemv, less dispatch)
            "    wa = ratio ** a",
        ]
    for c, k in enumerate(kinds):
        if k[0] == "g":
            cc, hc = "m1_new", "ha"
            src += [f"    b{c} = z{c} + w_new * f{c}", f"    b{c} += w_old * p{c}", f"    b{c} += soe[{c}]"]
        else:
            cc, hc = "half", "h"
            src.append(f"    b{c} = y{c} + half * f{c}")
        w = {"o": "ratio", "g": "wa"}.get(k[0], f"law{k[-1]}")
        src += [
            f"    c{c} = {cc}",
            f"    hc{c} = {hc}",
            f"    wt{c} = {w}",
            f"    cw{c} = c{c} * wt{c} / s{c}",
            f"    y{c} = b{c} + c{c} * f{c}",
            f"    y{c} += c{c} * (f{c} - p{c}) * r",
        ]
    # P (EC)^m E: y (the corrector's start, then each pass's), u the f that made it, g f(T, y)
    check = [
        "    if fv.__class__ is not ndarray or fv.shape != shape or fv.dtype is not f64:",
        f"        fv = check_fun_output(fv, {m}, T)",
    ]
    if twin:  # (the floats of fun(T, y) from its twin; the step's f their list)
        call = [f"    {each('g{c}')}, = fun(T, {each('y{c}')})"]
        check = []
    else:
        call = [f"    fv = fun(T, array(({each('y{c}')},)))", *check, f"    {each('g{c}')}, = fv.tolist()"]
    src += [
        f"    fun, mu = self.{'_m_twin' if twin else '_m_fun'}, self.mu",
        *call,
        "    nfev = 1",
        "    size = inf",
        "    for i in range(mu):",
        f"        {each('u{c}')} = {each('g{c}')}",
        *[f"        y{c} = b{c} + c{c} * u{c}" for c in C],
    ]
    src += [
        *["    " + line for line in call],
        "        nfev += 1",
        # (max(...) as its comparisons: the first of the largest, a NaN not taken after the first)
        "        new = abs(g0 - u0) * cw0",
        *[
            line
            for c in C[1:]
            for line in (
                f"        d = abs(g{c} - u{c}) * cw{c}",
                "        if d > new:",
                "            new = d",
            )
        ],
        "        if not (new > 0.1 and new < 0.5 * size):",
        "            break",
        "        size = new",
        "    self.stats.nfev += nfev",
        "    rtol = self.rtol",
        "    rr = r / (1.0 + r)",
        "    err = 0.0",
    ]
    for c in C:
        src += [
            f"    sn{c} = at{c} + rtol * abs(y{c})",
            f"    e{c} = wt{c} * ((g{c} - f{c} - (f{c} - p{c}) * r) * (q{c} * hc{c} * rr) + c{c} * (u{c} - g{c}))",
            f"    e = abs(e{c}) / (sn{c} if sn{c} > s{c} else s{c})",  # (max(s, sn))
            "    if not e <= err:",
            "        err = e if e == e else inf",
        ]
    src += [
        f"    ys, fs = [{each('y{c}')}], [{each('g{c}')}]",
        f"    ok = isfinite({each('y{c}', ' + ')} + ({each('g{c}', ' + ')}))",  # (as sum(ys) + sum(fs))
    ]
    ret = (
        f"return Step(T, h, None, {'fs' if twin else 'fv'}, [{each('e{c}')}], ok, j, err if isfinite(err) else inf, "
        f"(ys, fs, [{each('sn{c}')}]))"
    )
    step = ["def step(self, T, j, h, state, consts):", *head, *src, "    " + ret]
    quiet = _quiet_source(m, group, twin, head, src, ret)
    space: dict[str, Any] = {
        "EPUS_CAP": EPUS_CAP,
        "CLOSED": _CLOSED,
        "log1p": math.log1p,
        "expm1": math.expm1,
        "moment_pair": _moment_pair,
        "inf": math.inf,
        "isfinite": math.isfinite,
        "array": np.array,
        "ndarray": np.ndarray,
        "f64": np.dtype(float),
        "shape": (m,),
        "check_fun_output": check_fun_output,
        "Step": _Step,
        "np": np,
        "capped_lattice_step": capped_lattice_step,
        "clock_step": clock_step,
        "on_lattice": on_lattice,
        "SLACK": LATTICE_SLACK,
        "OFF": _OFF_LATTICE,
    }
    exec(compile("\n".join(step + quiet), f"<fode unrolled small step {kinds}>", "exec"), space)
    step_fn = space["step"]
    step_fn.quiet = space["quiet"]  # (the quiet steps' loop, _Engine._quiet_small)
    return step_fn


def _quiet_source(m: int, group: bool, twin: bool, head: list[str], body: list[str], ret: str) -> list[str]:
    """The source of :func:`_unrolled_small`'s loop over the quiet steps (:meth:`_Engine._quiet_small`),
    ``quiet(self, ctrl, hnext, stop, t_end, h_max, marked, g_old, atol, state, consts)``: per step
    ``solve_adaptive``'s ``target`` (the lattice step nearest to ``hnext`` on the history clock,
    or ``t_n + hnext`` without a lattice), the step's ``body`` (the unrolled step's own lines),
    the events' check (each a marked component of ``y``), :meth:`_Engine._commit_lists`' usual
    commit and the controller's next length, until a step is not the usual one: returns
    ``(hnext, g_old, step)``, ``step`` the attempted one for the loop to take on (rejected, near
    an event, ending at ``stop`` or ``t_end``) or None (the loop's own attempt: a landing, off
    the lattice, shorter than ``min_lag``, the arrays full), the node's state kept as
    :meth:`_Engine._commit_lists` keeps it."""
    C = range(m)

    def each(fmt: str, sep: str = ", ") -> str:
        return sep.join(fmt.format(c=c) for c in C)

    src = [
        "def quiet(self, ctrl, hnext, stop, t_end, h_max, marked, g_old, atol, state, consts):",
        *head,
        f"    {each('ny{c}')} = {each('y{c}')}",  # (node n's y; y{c} the step's)
        "    node_f, node_p = fn, fprev",
        "    q_lat, accept, clock = self.lattice_q, ctrl.accept, self.clock",
        "    q_t, q_L, q_J, q_Z, q_F = self.t, self.L, self.J, self.Z, self.F",
        "    q_n, q_time, q_nfev = self.n, self._t_now, 0",
        "    q_full = q_t.size - 1",
        "    q_rtol = self.rtol",
        "    q_step = None",
        "    q_moved = False",
    ]
    if group:
        src += [
            "    q_U, q_tmp, q_wide = self.U, self._u_tmp, self._wide_cache",
            "    if q_tmp.shape != q_U.shape:",
            "        q_tmp = self._u_tmp = np.empty(q_U.shape)",
            "    q_last = self._m_last",
            "    q_fac = q_last[2] if q_last is not None and q_last[0] == q_n and q_last[1] is self._factor_cache else None",
            "    q_min = self.min_lag",
        ]
    loop = [
        "while True:",
        "    q_tn = q_time",  # (target's, in its order)
        "    if q_tn + 1.05 * hnext >= stop and stop - q_tn <= h_max:",
        "        break",
        "    if q_lat is None:",
        "        T = q_tn + hnext",
        "        j = None",
        "        h = T - q_tn - clock",
        "    else:",
        "        if not (hnext > 0.0 and hnext < inf):",
        "            break",
        "        j, h = capped_lattice_step(hnext, q_lat, h_max)",
        "        T, offset = clock_step(q_tn, clock, h)",
        "        if abs(offset) > SLACK * h and not on_lattice(offset, h, q_Z, q_L, q_n, atol, q_rtol):",
        "            break",
        "    if q_n >= q_full"
        + (" or h < q_min:" if group else ":"),  # (a grow, or the window's other commit)
        "        break",
        f"    {each('y{c}')} = {each('ny{c}')}",
        *body,
        "    if not err <= 1.0 or not ok:",  # (a NaN norm is inf: rejected either way)
        "        q_step = " + ret[len("return ") :],
        "        break",
        "    if marked is not None:",  # (a marked event's value: its component of y)
        "        g_new = [ys[i] for i in marked]",
        "        q_near = False",
        "        for q_a, q_b in zip(g_old, g_new):",
        "            if not q_a * q_b > 0.0:",
        "                q_near = True",
        "                break",
        "        if q_near:",
        "            q_step = " + ret[len("return ") :],
        "            break",
        "        g_old = g_new",
        "    if T == stop or T == t_end:",
        "        q_step = " + ret[len("return ") :],
        "        break",
        # the commit (_place_node, _commit_lists)
        "    q_n += 1",
        "    q_t[q_n] = T",
        "    q_J[q_n - 1] = OFF if j is None else j",
        "    clock = 0.0 if j is None else offset",  # (clock_step(t_n, clock, h)[1]: target's)
        "    q_time = T",
        "    q_L[q_n - 1] = h",
        "    q_Z[q_n] = ys",
        f"    q_F[q_n] = {'fs' if twin else 'fv'}",
        "    q_moved = True",
        f"    {each('ny{c}')} = {each('y{c}')}",
        f"    {each('p{c}')} = {each('f{c}')}",
        f"    {each('f{c}')} = {each('g{c}')}",
        f"    {each('s{c}')} = {each('sn{c}')}",
        "    hprev = h",
        "    node_p, node_f = node_f, fs",
    ]
    if group:
        loop += [
            "    q_c = self._factor_cache",
            "    q_fj = q_c.get(j)",
            "    if q_fj is None:",
            "        q_fj = self._factors(j, h)",
            "    if q_fac is None:",
            "        q_jp = int(q_J[q_n - 2])",
            "        q_fac = self._factor_cache.get(q_jp)",
            "        if q_fac is None:",
            "            q_fac = self._factors(None if q_jp == OFF else q_jp, float(q_L[q_n - 2]))",
            "    q_fac[1].dot(q_F[q_n - 2 : q_n], out=q_tmp)",  # A0 f_p + A1 f_(p+1)
            "    q_U += q_tmp",
            "    q_w = q_wide.get(j)",
            "    q_U *= self._wide_decay(j, q_fj[0]) if q_w is None else q_w",
            "    q_fac = q_fj",
        ]
    loop += [
        "    hnext = min(accept(h, err), h_max)",
        f"    if not min({each('s{c}')}) > 0.0:",  # (a scale 0: the array path's next step)
        "        break",
    ]
    nfev = "    self.stats.nfev += nfev"  # (the loop's count, added at its end)
    src += ["    " + (line if line != nfev else "    q_nfev += nfev") for line in loop]
    src += [
        "    self.stats.nfev += q_nfev",
        "    if q_moved:",  # (node n, its time, clock and window, and its floats, as _commit_lists keeps them)
        "        self.n, self.clock, self._t_now = q_n, clock, q_time",
        *(["        self.p = q_n - 1"] if group else []),
        f"        self._m_state = (q_n, ([{each('ny{c}')}], node_f, node_p, hprev, [{each('s{c}')}]) "
        f"if min({each('s{c}')}) > 0.0 else None)",
        *(["        self._m_last = (q_n, self._factor_cache, q_fac)"] if group else []),
        "    return hnext, g_old, q_step",
    ]
    return src


class _Engine:
    """Product integration on a growing non-uniform grid (exact window + SOE history)."""

    #: the float path's values of the last usual step's lengths ``(h, h_prev)`` (:meth:`_scalar_values`)
    _s_parts: tuple[float, ...] = (math.nan,) * 9

    def __init__(
        self,
        system: _Reduced,
        method: str,
        f0: np.ndarray,
        *,
        newton_tol: float = 1e-12,
        corrector_iterations: int = 1,
        history: str = "soe",
        span: float = 1.0,
        min_lag: float | None = None,
        soe_tol: float = 1e-12,
        rtol: float = 1e-6,
        atol: np.ndarray | float = 1e-9,
    ):
        if history not in ("soe", "direct"):
            raise ValueError(f"history must be 'soe' or 'direct', got {history!r}")
        self.sys = system
        self.method = method
        self.rect = method == "pi-rect"
        self.alpha = system.alpha
        m = system.m
        # what depends on the orders, the span and the history's lags and tolerance only: one
        # setup per such key, shared by the runs of a process (:func:`_order_setup`)
        soe = history == "soe"
        self.soe_tol = float(soe_tol)  # (the kernel's relative error, and the lattice's)
        # (the keys _Reduced has; the starting correction's power system has none)
        alpha_key = getattr(system, "alpha_key", None)
        high_key = getattr(system, "high_key", None)
        setup = _order_setup(
            tuple(self.alpha.tolist()) if alpha_key is None else alpha_key,
            tuple(system.high.tolist()) if high_key is None else high_key,
            system.n,
            float(span),
            None if min_lag is None else float(min_lag),
            float(soe_tol),
            soe,
            (_STIFF_LEVEL, _ACCUMULATION_CAP, _LATTICE_SPLIT, _LATTICE_TOL, COUPLED_BUDGET),
        )
        self.setup = setup
        self.one = setup.one
        self.groups: list[tuple[float, Any, float, float]] = list(setup.groups)
        self.whole_group = setup.whole_group
        self.one_mask = setup.one_mask
        self.gamma_a = list(setup.gamma_a)
        self.z0_groups = [system.z0[idx].copy() for _, idx, *_ in self.groups]
        self.q: np.ndarray | float = setup.q
        self.q_pow: Any = setup.q_pow
        self.a_single: float | None = setup.a_single
        self.stiff_gain = setup.stiff_gain
        self.secant_gain = setup.secant_gain
        # the halves y of the orders 1 + b in (1, 2) ("Orders"): (component, the group of b, the
        # column of v), each the product trapezoid of order 1 + b on the history of its f (v's);
        # their v columns take no part in the error norm ("Controller": v does not reach y)
        self.halves = setup.halves
        self.half_index = setup.half_index
        self.norm_mask = setup.norm_mask
        self.half_v = setup.half_v  # (their v columns)
        self.half_b = setup.half_b
        self.half_orders = setup.half_orders
        self.stats = NewtonStats()
        self.newton_tol = newton_tol
        self.mu = corrector_iterations
        self.rtol, self.atol = rtol, atol
        self.floored = setup.floored
        self.start_coef = setup.start_coef
        self.start_power = setup.start_power
        # the halves of the orders in (1, 2): min(span / h, cap)^b min(S(T - t0) / h, cap) ("Controller")
        self.half_coef = setup.half_coef
        if self.rect and self.halves:  # (pi-rect's carry and settle level, control.half_layer_law)
            self.half_coef = np.array([half_layer_law(float(b), span, rect=True)[0] for b in self.half_b])
        self.half_power = setup.half_power
        self.span = span
        self.per_unit_step = True  # weight the estimate per unit step (module docstring)
        # the starting correction (:mod:`.starting_correction`; set by solve_adaptive)
        self.correction: Any = None
        self._s_corr: Any = None  # (the float path's: .starting_correction.ScalarCorrection)
        self.scale = max(map(abs, system.z0.tolist()))  # (max |z0|, the values finite)
        self.jac = system.jac if system.user_jac is not None else None
        # one component of pece or pi-rect: float arithmetic (:meth:`_attempt_scalar`)
        self.scalar = m == 1 and method in ("pece", "pi-rect")
        cap = 256
        self.t = np.empty(cap)
        self.L = np.empty(cap)  # L[j] = t[j+1] - t[j]
        self.J = np.empty(cap, dtype=np.int64)  # lattice index of interval j (_OFF_LATTICE: none)
        self.Z = np.empty((cap, m))
        self.F = np.empty((cap, m))
        self.t[0] = 0.0
        self.n = 0
        self.p = 0  # first node of the exact window (older intervals live in the SOE moments)
        self.t0 = 0.0  # the start time t[0]; set_start moves both
        self._t_now = 0.0  # t[n] as a float
        # the exponential moments' time minus t[n]: the history clock's offset (clock_step)
        self.clock = 0.0
        self.Z[0] = system.z0
        self.F[0] = f0
        self.lattice_q = setup.lattice_q
        self._u_tmp = np.empty(0)  # (commit's product of a system, the shape of U)
        self.kernel: SOEKernel | None = None
        self.lattice_table: LatticeTable | None = None
        # the lattice steps' factors by lattice index, their 4th items and the halves' factors: the
        # process's for this kernel, orders and rule (:func:`.lattice_table.shared_rows`), bound at
        # the first lookup
        self._factor_cache: dict[int, tuple[np.ndarray, np.ndarray, list[np.ndarray], tuple]] = {}
        self._flat_cache: dict[int | None, tuple] = {}
        self._rows_bound = False
        self._off_factors: tuple[float, tuple] | None = None  # (h, _factors) of the last off-lattice h
        self._off_raw: tuple | None = None  # (h, kernel, E, A0, A1) of _half_factors' last off-lattice h
        self._half_cache: dict[int, list[np.ndarray]] = {}  # (_half_factors, by lattice index)
        self._wide_cache: dict[int, np.ndarray] = {}  # (_wide_decay, by lattice index)
        if setup.kernel is not None:
            self.min_lag = setup.min_lag
            self.kernel = setup.kernel
            self.soe_w = list(setup.soe_w)
            # exponential moments of the absorbed intervals, decayed to the current time t_n
            self.U = np.zeros((self.kernel.lam.size, m))
            # the factors of every lattice step: one table over lam_l h_j = e^((s l + j) q) ("History";
            # the process's for this q), holding the steps from min_lag to the span (the compiled loops')
            assert self.lattice_q is not None
            table = shared_table(self.lattice_q, setup.lattice_split)
            assert setup.cover is not None  # (the lattice indices of min_lag and the span)
            for j_end in setup.cover:
                table.cover_step(self.kernel.k_lo, self.kernel.size, j_end)
            self.lattice_table = table
        if self.scalar:  # the floats and views of the scalar path (:meth:`_attempt_scalar`)
            self._s_fun = unchecked(system.user_fun)
            self._s_f64 = np.dtype(float)
            self._s_atol = atol.item(0) if atol.__class__ is np.ndarray else float(np.ravel(atol)[0])
            self._s_a = float(self.alpha[0])
            self._s_q = float(self.q)
            self._s_gain = float(self.secant_gain[0])
            self._s_ga = self.gamma_a[0] if self.groups else 1.0
            self._s_z0 = float(system.z0[0])
            self._s_U: Any = self.U[:, 0] if self.kernel is not None else None
            self._s_tmp: Any = np.empty(self.U.shape[0]) if self.kernel is not None else None
            self._s_t, self._s_y, self._s_f = 0.0, float(system.z0[0]), float(f0[0])
            self._s_h = self._s_fprev = math.nan  # the last interval's length and f at its left end
            self._s_j: int | None = None  # and its lattice index

        # a pece system of a few components: float arithmetic (:meth:`_attempt_small`)
        self.small = method == "pece" and 1 < m <= _SMALL_SYSTEM
        if self.small:
            # the group of each component (-1: order 1), q, the start law: the setup's
            self._m_group, self._m_q, self._m_start_law, dropped, half_parts = setup.small
            self._m_dropped = list(dropped)  # (whether each component is the v of a half)
            self._s_f64 = np.dtype(float)
            self._m_z0 = system.z0.tolist()
            self._m_atol = _as_list(atol, m)
            # per component: (group of b, v0, coef, p, b) of a half y of an order 1 + b in (1, 2),
            # and whether it is the v of one (weight 0 in the norm, _m_dropped)
            halves: list[tuple[int, float, float, float, float] | None] = [None] * m
            for c, _, vcol in self.halves:
                g, coef, power, b = half_parts[c]
                halves[c] = (g, self._m_z0[vcol], coef, power, b)
            self._m_halves = halves
            self._m_kept = setup.small_kept
            # per group: whether a component other than a half's v reads its rule (the v of a
            # half is not stepped: "Orders")
            self._m_needed = setup.small_needed
            # the user's own function, its value checked in _attempt_small (the arrays passed are
            # fresh, so the copy of _Reduced.fun is not needed), and the lift of the reduced rhs in
            # float arithmetic (_Reduced.lift): the user's n values, then those of the components
            # of order in (1, 2] for their v; the half of an order 2 reads its v
            self._m_fun = unchecked(system.user_fun)
            self._m_n = system.n
            self._m_lift = system.high.tolist() if system.high.size else None
            self._m_trap = list(zip(system.trap_half.tolist(), system.trap_v.tolist(), strict=True))
            # (n, _small_state's values at node n): the last node as floats
            self._m_state: tuple[int, Any] | None = None
        # order-1 components and at most one fractional group (a rebound, the contact system):
        # the usual step's loops written out (:func:`_unrolled_small`)
        self._m_unrolled: Callable[..., _Step] | None = None
        self._m_twin: Callable | None = None  # (fun's float twin, FLOAT_TWIN)
        self._m_consts: tuple = ()
        # (node n, the factor cache, the factors of the step to n) of _commit_lists' last usual commit
        self._m_last: tuple | None = None
        self._m_any_window = not self.groups  # (no group: no window, every node's step)
        if self.small and not self.halves and self._m_lift is None and len(self.groups) <= 1:
            if self.kernel is not None or not self.groups:
                self._m_unrolled, self._m_consts = self._unrolled_constants()
        # a lone half (one user component of an order 1 + b in (1, 2); :meth:`_attempt_lone_half`):
        # its v0, weight law (coef, p, b), order 1 + b with Gamma(1 + b), Gamma(2 + b),
        # Gamma(3 + b), the estimate's q and the tolerances of y and v
        self._m_lone: tuple[float, ...] | None = None
        lone = self.small and m == 2 and system.n == 1 and self.halves == ((0, 0, 1),)
        if lone and len(self.groups) == 1 and self.kernel is not None:  # (with the SOE history)
            g, coef, power, b = half_parts[0]
            ho = self.half_orders[g]
            assert ho is not None  # (the group of a half's v has its half's order)
            self._m_lone = (self._m_z0[1], coef, power, b, *ho, self._m_q[0], *self._m_atol)
        # (h, h', h^(1+b), M1, the window's two weights, min(span / h, cap)^b, h v0, h / h' and
        # the estimate's q h^(1+b) r / (1 + r)) of the lone half's last attempt after the first
        # node: functions of the two lengths alone, which most steps repeat (:meth:`_attempt_lone_half`)
        self._m_lone_parts: tuple[float, ...] = (math.nan,) * 10

    def _unrolled_constants(self) -> tuple[Callable[..., _Step], tuple]:
        """The unrolled step of this run's components (:func:`_unrolled_small`) and its constants:
        the group's order ``a``, ``a + 1``, ``a Gamma(a)``, ``Gamma(a + 1)``, ``Gamma(a + 2)``,
        ``Gamma(a)`` (NaN without a group), per component ``z0``, ``atol`` and the estimate's
        ``q``, and the start laws ``(coef, p)``."""
        kinds: list[tuple] = []
        laws: list[tuple[float, float]] = []
        for c, g in enumerate(self._m_group):
            law = self._m_start_law[c]
            if g >= 0:
                kinds.append(("g",))
            elif law is None:
                kinds.append(("o",))
            else:
                if law not in laws:
                    laws.append(law)
                kinds.append(("l", laws.index(law)))
        nan = math.nan
        a, _, g1, g2 = self.groups[0] if self.groups else (nan, None, nan, nan)
        ga = self.gamma_a[0] if self.groups else nan
        flat = [x for law in laws for x in law]  # (coef, p) of each
        consts = (a, a + 1.0, a * ga, g1, g2, ga, *self._m_z0, *self._m_atol, *self._m_q, *flat)
        self._m_twin = getattr(self._m_fun, FLOAT_TWIN, None)
        return _unrolled_small(tuple(kinds), self._m_twin is not None), consts

    def set_start(self, t0: float) -> None:
        self.t[0] = t0
        self.t0 = t0
        self._t_now = t0
        self.clock = 0.0
        self._s_t = t0

    @property
    def t_now(self) -> float:
        return self._t_now

    @property
    def y_now(self) -> np.ndarray:
        return self.Z[self.n]

    def lattice_step(self, h: float) -> tuple[float, int | None]:
        """The lattice step ``exp(j q)`` nearest to ``h`` (within ``exp(q/2)``, 2 %) and its index
        ``j`` (``h`` itself and None where there is no lattice: every order is 1)."""
        q = self.lattice_q
        if q is None or not (h > 0.0 and math.isfinite(h)):
            return h, None
        j = round(math.log(h) / q)
        return math.exp(j * q), j

    def _factors(
        self, j: int | None, h: float, absorb: bool = True
    ) -> tuple[np.ndarray, Any, list[np.ndarray], tuple]:
        """What a step of length ``h`` (``exp(j q)`` on the lattice) does to the exponential
        moments: ``(E, A, wE, flat)`` with ``E = e^(-lam h)`` as a column, ``A = [A0, A1]``
        (:func:`.soe.absorb_factors`; ``[A0 + A1, 0]`` for ``pi-rect``), ``wE`` the weights of
        each order times ``E`` and ``flat = (E, wE[0])`` as contiguous 1-D arrays (the scalar
        path's). On the lattice read from the run's :class:`.LatticeTable` (no exponentials) and
        cached per lattice index, in the process's caches for this kernel (:meth:`_bind_rows`:
        read only); off it computed (the last length's kept: its attempt, commit and absorb ask
        for it in turn). ``absorb=False`` (an attempt, which reads ``E`` alone): off the lattice
        ``A`` may be None, left to the commit that absorbs the interval (the run's last step,
        at ``t_end``, absorbs none)."""
        if j is not None:
            hit = self._factor_cache.get(j)
            if hit is None and not self._rows_bound:
                hit = self._bind_rows().get(j)
            if hit is not None:
                return hit
        else:
            last = self._off_factors
            if last is not None and last[0] == h and (not absorb or last[1][1] is not None):
                return last[1]
        kernel = self.kernel
        assert kernel is not None
        A: Any
        if j is None and not absorb:
            E = np.exp(-(kernel.lam * h))  # (absorb_factors' E)
            A = None
        elif j is None:
            raw = self._off_raw  # (_half_factors' of this length, where it took them)
            if raw is not None and raw[0] == h and raw[1] is kernel:
                E, A0, A1 = raw[2:]
            else:
                E, A0, A1 = absorb_factors(kernel.lam, h)
            A = np.stack([A0 + A1, np.zeros_like(A0)] if self.rect else [A0, A1], axis=1)
        else:  # (the products lam_l h_j on the lattice: one table, "History")
            assert self.lattice_table is not None
            E, A = self.lattice_table.factors(kernel.k_lo, kernel.size, j)
            if self.rect:
                A = np.stack([A[:, 0] + A[:, 1], np.zeros(kernel.size)], axis=1)
        shared = j is not None and len(self._factor_cache) < _FACTOR_CACHE
        if shared:  # (the process's runs read these: read only, and so is every view of them)
            E.setflags(write=False)
            A.setflags(write=False)
        wE = [w * E for w in self.soe_w]
        if shared:
            for x in wE:
                x.setflags(write=False)
        flat = (E, wE[0])
        out = (E[:, None], A, wE, flat)
        if j is None:
            self._off_factors = (h, out)
        elif shared:
            self._factor_cache[j] = out
            self._flat_cache[j] = flat
        return out

    def _bind_rows(self) -> dict:
        """Take the process's factor caches (:func:`.lattice_table.shared_rows`) for this run's
        lattice, kernel, weights and rule: every value :meth:`_factors` derives on the lattice
        is a function of these (and of ``j``) only, so runs that share them share the rows."""
        kernel = self.kernel
        assert kernel is not None and self.lattice_q is not None
        key = (
            self.lattice_q,
            self.lattice_table.split if self.lattice_table is not None else None,
            kernel.k_lo,
            kernel.size,
            self.rect,
            tuple(np.ascontiguousarray(w, dtype=float).tobytes() for w in self.soe_w),
        )
        self._factor_cache, self._flat_cache, self._half_cache = shared_rows(key)
        self._rows_bound = True
        return self._factor_cache

    def _half_factors(self, j: int | None, h: float) -> list[np.ndarray]:
        """Per order ``b``: ``w_l int_0^h e^(-lam_l u) du = w_l (A0 + A1)_l`` (``A`` of
        :meth:`_factors`), which integrates the exponential moments' part of ``v`` over a step of
        length ``h`` (the halves y, "Orders"); cached per lattice index as :meth:`_factors`."""
        if j is not None:
            hit = self._half_cache.get(j)
            if hit is not None:
                return hit
        last = self._off_factors
        if j is None and not self.rect and (last is None or last[0] != h or last[1][1] is None):
            # (off the lattice, A0 + A1 alone: absorb_factors' arrays kept for the commit's
            # _factors, which the run's last step, at t_end, does not ask for)
            kernel = self.kernel
            assert kernel is not None
            E, A0, A1 = absorb_factors(kernel.lam, h)
            self._off_raw = (h, kernel, E, A0, A1)
            total = A0 + A1
        else:
            A = self._factors(j, h)[1]  # (binds the process's caches, _bind_rows)
            total = A[:, 0] + A[:, 1]
        out = [w * total for w in self.soe_w]
        if j is not None and len(self._half_cache) < _FACTOR_CACHE:
            for x in out:  # (the process's runs read these: read only)
                x.setflags(write=False)
            self._half_cache[j] = out
        return out

    def step_length(self, T: float, j: int | None) -> float:
        """The length of the step from ``t_n`` to ``T``: on the lattice (index ``j``) the
        lattice step ``exp(j q)`` itself, the step on the history clock (``T`` is its end
        rounded, :func:`.adaptive_small.clock_step`), else ``T`` minus the clock's time."""
        if j is None:  # (from the clock's time: the step brings it back to the node time)
            return T - self._t_now - self.clock
        return math.exp(j * self.lattice_q)  # type: ignore[operator]

    def attempt(self, T: float, j: int | None = None, h: float | None = None) -> _Step:
        """Step from ``t_n`` to ``T`` (not committed) with the exact weights of that step; ``j``:
        the lattice step ``exp(j q)`` that ends at ``T`` on the history clock, and ``h`` that
        length where the caller has it (``solve_adaptive``'s ``target``; else
        :meth:`step_length`)."""
        if self.scalar:
            return self._attempt_scalar(T, j, h)
        if self._m_lone is not None and self.n - self.p <= 1:  # (_attempt_small's lone half, directly)
            cached = self._m_state
            if cached is not None and cached[0] == self.n and cached[1] is not None:
                yn, fn, f_last, hprev, scale = cached[1]
                fprev = fn if f_last is None else f_last  # (read on later steps only)
                h_step = self.step_length(T, j) if h is None else h
                return self._attempt_lone_half(T, j, h_step, yn, fn, fprev, hprev, scale)
        unrolled = self._m_unrolled
        if unrolled is not None and self.small and self.per_unit_step:
            n = self.n
            k = n - self.p
            if k == 1 or (k and self._m_any_window):  # (the usual step: _unrolled_small)
                cached = self._m_state
                state = cached[1] if cached is not None and cached[0] == n else self._small_state()
                if state is not None:
                    return unrolled(
                        self, T, j, self.step_length(T, j) if h is None else h, state, self._m_consts
                    )
        if self.small and (self.n - self.p <= _SCALAR_WINDOW or not self.groups):
            small = self._attempt_small(T, j, h)
            if small is not None:
                return small
        n = self.n
        if h is None:
            h = self.step_length(T, j)
        yn, fn = self.Z[n], self.F[n]
        base, pred, c1 = self._history(n, T, h, yn, fn, j)
        if self.halves:
            self._half_history(n, T, h, yn, fn, j, base, pred, c1)
            if self.method != "pi-trap":  # the v of a half: not stepped ("Orders"), y = y_n + 0 f(T)
                v = self.half_v
                base[v] = pred[v] = yn[v]
                c1[v] = 0.0
        corr = self.correction
        if corr is not None:  # the starting correction (:mod:`.starting_correction`)
            dbase, dc1, corr_state = corr.prepare(self, T, j)
            base = base + dbase
            pred = pred + dbase + dc1 * fn
            c1 = c1 + dc1
        fun = self.sys.fun
        ok = True
        # error per unit step in the fractional sense, capped (see the module docstring)
        if n > 0 and self.per_unit_step:
            if self.floored.size:  # the start layer's elapsed time S(T - t0) ("Controller")
                elapsed = np.full(self.alpha.size, T - self.t0)
                elapsed[self.floored] = self.start_coef * (T - self.t0) ** self.start_power
                wgt: Any = unit_step_weight(self.alpha, elapsed, h)
            else:  # (unit_step_weight, in float arithmetic where one order serves every component)
                ratio = min((T - self.t0) / h, EPUS_CAP)
                wgt = ratio**self.a_single if self.a_single is not None else ratio**self.alpha
        else:
            wgt = 1.0
        if self.halves:
            # (the v of a half: no part in the norm; a half: min(span / h, cap)^b min(S(T - t0) / h, cap),
            # on the first step too, "Controller")
            wgt = np.where(self.norm_mask, wgt, 0.0)
            if n == 0 or self.per_unit_step:
                start = np.minimum(self.half_coef * (T - self.t0) ** self.half_power / h, EPUS_CAP)
                wgt[self.half_index] = min(self.span / h, EPUS_CAP) ** self.half_b * start
        stats = self.stats
        method = self.method
        # the first step and steps across a jump: the embedded rectangle rule's estimate
        slope = None if (n == 0 or not self.per_unit_step) else fn - self.F[n - 1]
        h_prev = float(self.L[n - 1]) if n > 0 else math.nan
        q: Any = self.q  # (a float where one order serves every component)
        prev = None if slope is None else PreviousInterval(slope, h_prev, q, self.q_pow, False)
        if method == "pece":
            if slope is not None:  # the trapezoid with f(T) extrapolated linearly ("History")
                pred = pred + c1 * slope * (h / h_prev)
            # P (EC)^m E: correct until the next correction would move y by less than a tenth
            # of the tolerance (or m = mu, or the corrections stop contracting)
            inv_scale = wgt / (self.atol + self.rtol * np.abs(yn)) if self.mu > 1 else None
            y, f, y_used, f_used, nfev = pece_stage(fun, T, pred, base, c1, inv_scale, self.mu)
            stats.nfev += nfev
            f_est, fu_est, prev_est = (
                (f, f_used, prev) if corr is None else corr.shifted(self, corr_state, T, f, f_used, prev)
            )
            est = pece_error(y, pred, f_est, fn, fu_est, c1, h, prev_est)
            if prev is None and self.halves:
                # (a half's first-step estimate M1 (f(T, y^P) - f_n) as its terms, not as y - y^P,
                # whose rounding its weight would carry: as the float path's)
                hi = self.half_index
                est[hi] = c1[hi] * (f_used[hi] - fn[hi])
        elif method == "pi-trap":
            guess = pred if np.all(np.isfinite(pred)) else yn
            c1_vec = np.full(yn.size, c1) if isinstance(c1, float) else c1
            y, f, ok = trapezoid_stage(
                fun, T, base, c1_vec, guess, self.jac, stats, tol=self.newton_tol, scale=self.scale
            )
            f_est, _, prev_est = (
                (f, f, prev) if corr is None else corr.shifted(self, corr_state, T, f, f, prev)
            )
            est = trapezoid_error(f_est, fn, c1, h, prev_est)
        else:  # pi-rect
            y = pred
            f = fun(T, y)
            stats.nfev += 1
            est = rectangle_error(f, fn, c1)
        smooth = slope is not None and not self.rect
        est *= wgt
        if method == "pi-trap" and ok and math.isfinite(float(np.sum(est))):
            # (the halves of orders in (1, 2): the step's own filter, as for an oscillating mode)
            weighted = c1 * wgt * self.stiff_gain if smooth and not self.halves else None
            est = self._stiff_filter(T, y, f, c1, weighted, est)
        elif method == "pece" and smooth and y.size == 1:
            est = self._secant_filter(y - y_used, f - f_used, yn, c1 * wgt * self.secant_gain, est)
        ok = ok and math.isfinite(float(np.sum(y)) + float(np.sum(f)))
        err = None
        if self.halves:  # (the norm without the halves' v, whose scale may be 0: v is not stepped)
            mask = self.norm_mask
            atol = np.broadcast_to(self.atol, yn.shape)[mask]
            err = error_norm(est[mask], yn[mask], y[mask], self.rtol, atol)
        return _Step(T, h, y, f, est, ok, j, err)

    def _small_state(self) -> tuple[list, list, list | None, float, list] | None:
        """The last node's values as Python floats for :meth:`_attempt_small`: ``(y_n, f_n,
        f_(n-1), h_(n-1), scale)`` (``scale = atol + rtol |y_n|``; ``f_(n-1)`` None and ``h_(n-1)``
        NaN at the first node), kept by :meth:`commit` and read from the arrays whenever the run
        is at another node than the one they were taken at; None where a scale is 0 (the array
        path takes that step)."""
        n = self.n
        cached = self._m_state
        if cached is not None and cached[0] == n:
            return cached[1]
        yn = self.Z[n].tolist()
        rtol = self.rtol
        scale = [a + rtol * abs(y) for a, y in zip(self._m_atol, yn, strict=True)]
        state = None
        if _scales_positive(scale, self._m_kept):
            fprev = self.F[n - 1].tolist() if n > 0 else None
            state = (yn, self.F[n].tolist(), fprev, float(self.L[n - 1]) if n > 0 else math.nan, scale)
        self._m_state = (n, state)
        return state

    def _attempt_small(self, T: float, j: int | None, h: float | None) -> _Step | None:
        """:meth:`attempt` of a ``pece`` system of a few components (at most
        :data:`_SMALL_SYSTEM`; a rebound's contact phase, the reduction of an order in (1, 2))
        in float arithmetic, per component: the same history (window moments by
        :func:`_moment_pair`, one product with the exponential moments per order), corrector
        start (the trapezoid with ``f(T)`` extrapolated, "History"), corrector passes, estimate
        and weights, and the error norm of :func:`.control.error_norm`, stored on the step. None
        (the array path takes the step) where a tolerance scale ``atol_i + rtol |y_i|`` is 0.
        ``fun``'s value is checked as by :func:`.problem.checked_rhs` (inlined: one call less per
        evaluation); the step's ``y`` array is made only where it is read (:class:`_Step`)."""
        n = self.n
        cached = self._m_state
        state = cached[1] if cached is not None and cached[0] == n else self._small_state()
        if state is None:
            return None
        yn, fn, f_last, hprev, scale = state
        fprev: list = fn if f_last is None else f_last  # (read on later steps only)
        p = self.p
        k = n - p
        if h is None:
            h = self.step_length(T, j)
        if k <= 1 and self._m_lone is not None:
            return self._attempt_lone_half(T, j, h, yn, fn, fprev, hprev, scale)
        half = 0.5 * h
        smooth = n > 0 and self.per_unit_step
        if smooth:
            r = h / hprev
            ratio = min((T - self.t0) / h, EPUS_CAP)
        else:
            r = ratio = 0.0
        # per order: (h^a, M1 = h^a / Gamma(a+2), the weight of f_n, the window's weights, the
        # exponential moments' part of each component) (module docstring, "History")
        orders = []
        groups = self.groups
        if groups:
            if k == 1:  # the usual window: the last interval alone (near end at t_n: T - t_n = h)
                near, length, Fw = [h], [hprev], [fprev]
            elif k:
                near = (T - self.t[p + 1 : n + 1]).tolist()
                length = self.L[p:n].tolist()
                Fw = self.F[p:n].tolist()
            wE = None
            if self.kernel is not None and n:  # (at the first node the moments are all zero)
                fac = self._factor_cache.get(j)  # type: ignore[arg-type]  # (j = None is never a key)
                wE = (fac if fac is not None else self._factors(j, h, absorb=False))[2]
            U = self.U if self.kernel is not None else None  # (history="direct": no moments)
            gamma_a = self.gamma_a
            half_orders = self.half_orders
            needed = self._m_needed
            for g, (a, _, g1, g2) in enumerate(groups):
                weights = []
                soe = None
                m1_prev = ha = m1_new = 0.0
                if needed[g]:  # (a group of the halves' v alone has no rule to take)
                    ha = h**a
                    m1_new = ha / g2
                    ga = gamma_a[g]
                    for i in range(k):
                        ni, li = near[i], length[i]
                        m0i, m1i = (
                            closed_moments(ni, li, a, ga)
                            if ni < _CLOSED * li
                            else _moment_pair(ni, li, a, ga)
                        )
                        weights.append(m0i - m1i + m1_prev)
                        m1_prev = m1i
                    # (no moments yet at the first node: their product is +0.0, added as in later
                    # steps; the first step's trials then need no factors, only the accepted one's commit)
                    if self.kernel is not None:
                        soe = [0.0] * len(fn) if wE is None else (wE[g] @ U).tolist()
                half_terms = None
                ho = half_orders[g]
                if ho is not None:  # the halves y of order 1 + a ("Orders")
                    ap, gap, gap1, gap2 = ho
                    hap = h**ap
                    m1n = hap / gap2
                    if k == 1:  # the usual window: the last interval (near = h)
                        hw: Any = _half_last_interval(h, length[0], ap, gap, hap / gap1, m1n, False, hap)
                    else:
                        if k == 0:
                            window: tuple = ([], [])
                            now: tuple = window
                        else:  # (the window seen from T and from t_n, where the last interval ends)
                            window = (near, length)
                            now = ((self._t_now - self.t[p + 1 : n + 1]).tolist(), length)
                        hw = _half_window_weights(k, ap, gap, hap / gap1, m1n, False, window, now)
                    ysoe = None
                    if self.kernel is not None:  # (as soe: +0.0 at the first node)
                        ysoe = [0.0] * len(fn) if wE is None else (self._half_factors(j, h)[g] @ U).tolist()
                    half_terms = (hap, m1n, hw, ysoe)
                orders.append((ha, m1_new, ha / g1 - m1_new + m1_prev, weights, soe, ratio**a, half_terms))
        # per component: the trapezoid rule without f(T) (base), the weight M1 of f(T), h^a and
        # the per-unit-step weight ("Controller"), the corrector's start (pred) and the weight of
        # a correction in the tolerance (cw)
        base: list[float] = []
        c1: list[float] = []
        hpow: list[float] = []
        wgt: list[float] = []
        pred: list[float] = []
        cw: list[float] = []
        one_weight = ratio
        elapsed = T - self.t0
        z0 = self._m_z0
        start_law = self._m_start_law
        halves = self._m_halves
        dropped = self._m_dropped
        span = self.span
        for c, g in enumerate(self._m_group):
            fc = fn[c]
            if dropped[c]:  # the v of a half: not stepped ("Orders"), its y = y_n + 0 f(T)
                base.append(yn[c])
                c1.append(0.0)
                hpow.append(0.0)
                wgt.append(0.0)
                cw.append(0.0)
                pred.append(yn[c])
                continue
            hf = halves[c]
            if hf is not None:  # y_n + h v0 + I^(1+b)[f~](T) - I^(1+b)[f~](t_n) ("Orders")
                gh, v0, hcoef, hpw, hb = hf
                hc, cc, h_weights, soe = orders[gh][6]  # type: ignore[misc]  # (a half's group has them)
                b = yn[c] + h * v0 + h_weights[k] * fc
                for i in range(k):
                    b += h_weights[i] * Fw[i][c]
                if soe is not None:
                    b += soe[c]
                wc = min(span / h, EPUS_CAP) ** hb * min(hcoef * elapsed**hpw / h, EPUS_CAP)
            elif g < 0:
                b = yn[c] + half * fc
                cc, hc = half, h
                law = start_law[c]  # y of an order in (1, 2]: S(T - t0) / h ("Controller")
                wc = one_weight if law is None else min(law[0] * elapsed ** law[1] / h, EPUS_CAP)
            else:
                hc, cc, w_new, weights, soe, wc, _ = orders[g]
                b = z0[c] + w_new * fc
                for i in range(k):
                    b += weights[i] * Fw[i][c]
                if soe is not None:
                    b += soe[c]
            base.append(b)
            c1.append(cc)
            hpow.append(hc)
            # (a half's weight on the first step too: its error is carried as the others', "Controller")
            wv = wc if smooth or (hf is not None and n == 0) else 1.0
            wgt.append(wv)
            cw.append(cc * wv / scale[c])
            pc = b + cc * fc
            if smooth:  # the trapezoid, f(T) extrapolated linearly ("History")
                pc += cc * (fc - fprev[c]) * r
            pred.append(pc)
        # P (EC)^m E as in :meth:`attempt`: while the next correction would move y by more than
        # a tenth of the tolerance and the corrections contract
        fun, array, ndarray, f64 = self._m_fun, np.array, np.ndarray, self._s_f64
        nu, lift, trap = self._m_n, self._m_lift, self._m_trap
        shape = (nu,)
        # (the reduced rhs in float arithmetic: the user's f of y, lifted as by _Reduced.lift)
        fv = fun(T, array(pred if lift is None else pred[:nu]))
        if fv.__class__ is not ndarray or fv.shape != shape or fv.dtype is not f64:
            fv = check_fun_output(fv, nu, T)
        f_used = fv.tolist()
        if lift is not None:
            f_used += [f_used[i] for i in lift]
            for c, vcol in trap:
                f_used[c] = pred[vcol]
        nfev = 1
        y, f = pred, f_used
        size = math.inf
        for i in range(self.mu):
            if i:
                f_used = f
            y = [b + c * g for b, c, g in zip(base, c1, f_used, strict=True)]
            fv = fun(T, array(y if lift is None else y[:nu]))
            if fv.__class__ is not ndarray or fv.shape != shape or fv.dtype is not f64:
                fv = check_fun_output(fv, nu, T)
            f = fv.tolist()
            if lift is not None:
                f += [f[i] for i in lift]
                for c, vcol in trap:
                    f[c] = y[vcol]
            nfev += 1
            new = max([abs(u - v) * c for u, v, c in zip(f, f_used, cw, strict=True)])
            if not (new > 0.1 and new < 0.5 * size):
                break
            size = new
        self.stats.nfev += nfev
        # the estimate per component (smooth: interpolation_error plus the corrector's defect) and
        # the error norm of :func:`.control.error_norm`: atol + rtol max(|y_n|, |y|) is the larger of
        # the two nodes' scales (rounding is monotonic); the new node's scales are kept for the next step
        rtol = self.rtol
        err = 0.0
        est: list[float] = []
        scale_new: list[float] = []
        rr = r / (1.0 + r) if smooth else 0.0
        for w, u, g, gp, qc, hc, c, fu, yc, sc, ac, out in zip(
            wgt, f, fn, fprev, self._m_q, hpow, c1, f_used, y, scale, self._m_atol, dropped, strict=True
        ):
            s_new = ac + rtol * abs(yc)
            scale_new.append(s_new)
            if out:  # (the v of a half: no part in the norm)
                est.append(0.0)
                continue
            ec = w * ((u - g - (g - gp) * r) * (qc * hc * rr) + c * (fu - u) if smooth else c * (fu - g))
            est.append(ec)
            e = abs(ec) / max(sc, s_new)
            if not e <= err:  # (NaN: inf)
                err = e if e == e else math.inf
        ok = math.isfinite(sum(y) + sum(f))
        # (est a list: the norm is stored; y made when read)
        norm = err if math.isfinite(err) else math.inf
        return _Step(T, h, None, fv if lift is None else f, est, ok, j, norm, (y, f, scale_new))

    def _attempt_lone_half(
        self, T: float, j: int | None, h: float, yn: list, fn: list, fprev: list, hprev: float, scale: list
    ) -> _Step:
        """:meth:`_attempt_small` of a lone half, one user component of an order ``1 + b`` in
        (1, 2) (the reduced ``(y, v)``, ``v`` not stepped: "Orders"), with the SOE history, where
        the window holds at most one interval (every step but those below ``min_lag``): the same
        float operations in the same order on ``y`` alone (``v``'s value ``y_n + 0 f(T)``, its
        estimate 0 and out of the norm, its ``f`` that of ``y``, as there), without the
        per-component loops (:meth:`_lone_step`, as a step)."""
        return self._lone_as_step(T, j, h, self._lone_step(T, j, h, yn, fn, fprev, hprev, scale))

    def _lone_as_step(self, T: float, j: int | None, h: float, values: tuple) -> _Step:
        """The step of :meth:`_lone_step`'s values."""
        y, yv, u, ec, s_new, err, ok = values
        fs = [u, u]
        s_v = self._m_lone[-1] + self.rtol * abs(yv)  # type: ignore[index]  # (v's atol + rtol |v|)
        return _Step(T, h, None, fs, [ec, 0.0], ok, j, err, ([y, yv], fs, [s_new, s_v]))

    def _lone_step(
        self, T: float, j: int | None, h: float, yn: list, fn: list, fprev: list, hprev: float, scale: list
    ) -> tuple[float, float, float, float, float, float, bool]:
        """The lone half's step (:meth:`_attempt_lone_half`) as floats: ``y``, ``v``, ``f(T, y)``,
        ``y``'s estimate, its tolerance scale, the error norm and whether the values are finite;
        ``_m_lone`` holds the run's constants."""
        v0, hcoef, hpw, hb, ap, gap, gap1, gap2, qc, atol_y, atol_v = self._m_lone  # type: ignore[misc]
        n = self.n
        smooth = n > 0 and self.per_unit_step
        f_n, f_p = fn[0], fprev[0]
        # the half's window weights (_half_window_weights: the interval seen from T and from t_n)
        parts = self._m_lone_parts
        if n and parts[0] == h and parts[1] == hprev:  # (the last attempt's: the same lengths)
            hap, m1n, w_old, w_new, span_pow, hv0, r, ce = parts[2:]
        else:
            hap = h**ap
            m1n = hap / gap2
            span_pow = min(self.span / h, EPUS_CAP) ** hb
            hv0 = h * v0
            if n:
                w_old, w_new = _half_last_interval(h, hprev, ap, gap, hap / gap1, m1n, False, hap)
                r = h / hprev
                ce = qc * hap * (r / (1.0 + r))  # (the estimate's factor of the interpolation error)
                self._m_lone_parts = (h, hprev, hap, m1n, w_old, w_new, span_pow, hv0, r, ce)
        if n:
            # the exponential moments integrated over the step (y's column of U: its f is v's)
            wH = self._half_cache.get(j)  # type: ignore[arg-type]  # (j = None is never a key)
            if wH is None:
                wH = self._half_factors(j, h)
            b = yn[0] + hv0 + w_new * f_n
            b += w_old * f_p
            b += wH[0].dot(self.U).tolist()[0]  # (np.dot: matmul's gemv, its call less dear)
        else:  # (the first node: no window, no moments yet; their product is +0.0)
            b = yn[0] + hv0 + (hap / gap1 - m1n + 0.0) * f_n
            b += 0.0
        # (a half's weight on the first step too: its error is carried as the others', "Controller")
        wv = span_pow * min(hcoef * (T - self.t0) ** hpw / h, EPUS_CAP) if n == 0 or smooth else 1.0
        cw = m1n * wv / scale[0]
        pc = b + m1n * f_n
        if smooth:  # the trapezoid, f(T) extrapolated linearly ("History")
            d = f_n - f_p
            pc += m1n * d * r
        # P (EC)^m E (the v's terms of _attempt_small's loop are 0: the test reads y's alone)
        fun, array, ndarray, f64 = self._m_fun, np.array, np.ndarray, self._s_f64
        v_n = yn[1]
        fv = fun(T, array([pc]))
        if fv.__class__ is not ndarray or fv.shape != (1,) or fv.dtype is not f64:
            fv = check_fun_output(fv, 1, T)
        fu = fv.tolist()[0]
        nfev = 1
        y, yv, u = pc, v_n, fu
        size = math.inf
        for i in range(self.mu):
            if i:
                fu = u
            y = b + m1n * fu
            yv = v_n + 0.0 * fu
            fv = fun(T, array([y]))
            if fv.__class__ is not ndarray or fv.shape != (1,) or fv.dtype is not f64:
                fv = check_fun_output(fv, 1, T)
            u = fv.tolist()[0]
            nfev += 1
            new = abs(u - fu) * cw
            if not (new > 0.1 and new < 0.5 * size):
                break
            size = new
        self.stats.nfev += nfev
        # the estimate (interpolation error plus the corrector's defect) and its norm
        rtol = self.rtol
        s_new = atol_y + rtol * abs(y)
        if smooth:
            ec = wv * ((u - f_n - d * r) * ce + m1n * (fu - u))
        else:  # (the first step, a jump: the embedded rectangle rule's M1 (f(T, y^P) - f_n))
            ec = wv * (m1n * (fu - f_n))
        e = abs(ec) / max(scale[0], s_new)
        ok = math.isfinite(y + yv + (u + u))  # (as sum(ys) + sum(fs) of _attempt_small)
        return y, yv, u, ec, s_new, e if math.isfinite(e) else math.inf, ok

    def _attempt_scalar(self, T: float, j: int | None, h: float | None) -> _Step:
        """:meth:`attempt` of a one-component ``pece`` or ``pi-rect`` run in float arithmetic
        (:meth:`_scalar_values`, as a step): ``f`` and the estimate are floats on the step, and
        the error norm is stored on it."""
        if h is None:
            h = self.step_length(T, j)
        y, f, est, ok, err = self._scalar_values(T, j, h)
        # (y as a float in the lists, its array made when read)
        return _Step(T, h, None, f, est, ok, j, err, ([y], [f], []))

    def _scalar_values(self, T: float, j: int | None, h: float) -> tuple[float, float, float, bool, float]:
        """The step of :meth:`_attempt_scalar` as floats ``y``, ``f(T, y)``, the estimate, whether
        ``y`` and ``f`` are finite and the error norm (inf where not finite): the same rules as
        :meth:`attempt` (history, corrector passes, estimate, secant filter, error norm), with
        numpy only for the exponential moments (one dot product) and ``fun``'s argument. The last
        step's values are read from the floats :meth:`commit` keeps (``_s``)."""
        yn, fn = self._s_y, self._s_f
        n = self.n
        rect = self.rect
        p_T = 0.0  # (a folded correction's p(T): f enters as f - p(T), ScalarCorrection.fold)
        corr_state: tuple | None = None
        p = self.p
        k = n - p
        if self.groups:
            parts = self._s_parts
            if k == 1 and parts[0] == h and parts[1] == self._s_h:  # (the last attempt's lengths)
                ha, m0_new, c1, m0i, m1_prev, r, ce = parts[2:]
            else:
                a, _, g1, g2 = self.groups[0]
                ha = h**a
                m0_new = ha / g1
                c1 = ha / g2
                m1_prev = 0.0
                if k == 1:  # the usual window: the last interval alone (_moment_pair's closed form, inline)
                    hp = self._s_h
                    if h < _CLOSED * hp:
                        ga = self._s_ga
                        l1 = math.log1p(hp / h)
                        d0 = ha * math.expm1(a * l1)
                        d1 = h * ha * math.expm1((a + 1.0) * l1)
                        m0i = d0 / (a * ga)
                        m1_prev = ((h + hp) * d0 / a - d1 / (a + 1.0)) / (hp * ga)
                    else:
                        m0i, m1_prev = _moment_pair(h, hp, a, self._s_ga)
                    r = h / hp
                    ce = self._s_q * ha * (r / (1.0 + r))  # (the estimate: interpolation error)
                    self._s_parts = (h, hp, ha, m0_new, c1, m0i, m1_prev, r, ce)
            known = self._s_z0
            wE = None  # (the weighted factors w e^(-lam h): the moments' product)
            if self.kernel is not None and n:
                flat = self._flat_cache.get(j)  # (j = None is never a key)
                if flat is None:
                    flat = self._factors(j, h, absorb=False)[3]
                wE = flat[1]
                known += wE.dot(self._s_U).item()  # (a float: the step's arithmetic in floats)
            elif self.kernel is not None:  # (the first node: no moments yet, their product +0.0;
                known += 0.0  # the first step's trials need no factors, only the accepted one's commit)
            wts: list | None = None
            if k == 1:
                known += (m0i if rect else m0i - m1_prev) * self._s_fprev
            elif k:
                ga = self._s_ga
                near = (T - self.t[p + 1 : n + 1]).tolist()
                length = self.L[p:n].tolist()
                Fw = self.F[p:n, 0].tolist()
                wts = [] if self._s_corr is not None else None  # (the correction's window weights)
                for i in range(k):
                    m0i, m1i = _moment_pair(near[i], length[i], a, ga)
                    w = m0i if rect else m0i - m1i + m1_prev
                    known += w * Fw[i]
                    if wts is not None:
                        wts.append(w)
                    m1_prev = m1i
            if rect:
                base = known
                pred = known + m0_new * fn
            else:
                base = known + (m0_new - c1 + m1_prev) * fn
                if self._s_corr is not None:  # the starting correction (:mod:`.starting_correction`)
                    base, c1, corr_state = self._scalar_correction(
                        T, wE, n, k, base, c1, m0_new - c1 + m1_prev, [m0i - m1_prev] if k == 1 else wts
                    )
                pred = base + c1 * fn
                if n > 0 and self.per_unit_step:  # the trapezoid, f(T) extrapolated ("History")
                    pred += c1 * (fn - self._s_fprev) * (r if k == 1 else h / self._s_h)
                if corr_state is not None and corr_state[0] == "folded":  # (f extrapolated: r + p)
                    p_T = corr_state[1]
                    p_prev, p_n = self._s_corr.p_nodes
                    if n > 0 and self.per_unit_step:
                        pred += c1 * ((p_n - p_T) + (p_n - p_prev) * (h / self._s_h))
                    else:
                        pred += c1 * (p_n - p_T)
        else:  # order 1
            ha = h
            c1 = 0.5 * h
            base = yn + c1 * fn
            pred = yn + h * fn
        smooth = n > 0 and self.per_unit_step
        wgt = min((T - self.t0) / h, EPUS_CAP) ** self._s_a if smooth else 1.0
        smooth = smooth and not rect
        # fun's value checked as by problem.checked_rhs (inlined: one call less per evaluation)
        fun, arr, check = self._s_fun, np.array, check_fun_output
        ndarray, one, f64 = np.ndarray, (1,), self._s_f64
        fv = fun(T, arr((pred,)))
        if fv.__class__ is not ndarray or fv.shape != one or fv.dtype is not f64:
            fv = check(fv, 1, T)
        f_used = fv.item() - p_T
        nfev = 1
        atol, rtol = self._s_atol, self.rtol
        scale = atol + rtol * abs(yn)
        if rect:
            y, f = pred, f_used
            est = c1 * (f - fn)
        else:
            # P (EC)^m E: correct while the next correction would still move y by more than a
            # tenth of the (weighted) tolerance and the corrections contract (as pece_stage)
            control = self.mu > 1 and scale > 0.0
            inv_scale = wgt / scale if control else 0.0
            y_used = y = f = pred
            size = math.inf
            for i in range(self.mu if control else 1):
                if i:
                    f_used, y_used = f, y
                y = base + c1 * f_used
                fv = fun(T, arr((y,)))
                if fv.__class__ is not ndarray or fv.shape != one or fv.dtype is not f64:
                    fv = check(fv, 1, T)
                f = fv.item() - p_T
                nfev += 1
                new = abs(c1 * (f - f_used)) * inv_scale
                if not (new > 0.1 and new < 0.5 * size):
                    break
                size = new
            if not smooth:
                est = c1 * (f_used - fn)
            elif (
                corr_state is None or corr_state[0] == "folded"
            ):  # interpolation_error in floats, plus the corrector's defect (folded: of r)
                if k != 1 or not self.groups:  # (else the usual window's, above)
                    r = h / self._s_h
                    ce = self._s_q * ha * (r / (1.0 + r))
                est = (f - fn - (fn - self._s_fprev) * r) * ce
                est += c1 * (f_used - f)
            else:  # (corrected: the estimate of r, f less the fit, StartingCorrection.shifted)
                r = h / self._s_h
                if corr_state[0] == "implicit":  # (the fit passes through f at the step's nodes:
                    d_new = d_prev = 0.0  # its r is zero there; the estimate of f itself)
                else:  # (explicit: the fit's shift, known before the corrector)
                    _, d_new, d_prev = corr_state
                est = (f - d_new - fn - (fn - self._s_fprev - d_prev) * r) * (
                    self._s_q * ha * (r / (1.0 + r))
                )
                est += c1 * (f_used - f)
        self.stats.nfev += nfev
        est *= wgt
        if smooth and scale > 0.0:  # the secant filter (:meth:`_secant_filter`)
            u = (y - y_used) / scale
            uu = u * u
            if uu > 1e-24 * (yn / scale) * (yn / scale) and math.isfinite(uu):
                rho = u * ((f - f_used) / scale) / uu
                if rho < 0.0:
                    est /= 1.0 - c1 * wgt * self._s_gain * rho
        ok = math.isfinite(y) and math.isfinite(f)
        # the error norm of :func:`.control.error_norm` for one component
        scale = atol + rtol * max(abs(yn), abs(y))
        err = abs(est) / scale if scale > 0.0 else (0.0 if est == 0.0 else math.inf)
        return y, f, est, ok, err if math.isfinite(err) else math.inf

    def _scalar_correction(
        self,
        T: float,
        wE: np.ndarray | None,
        n: int,
        k: int,
        base: float,
        c1: float,
        w_new: float,
        wts: Any,
    ) -> tuple[float, float, tuple]:
        """The starting correction of a float-path step (:class:`.starting_correction.ScalarCorrection`):
        ``Q[s^gamma]`` of the corrected powers by this step's own weights (the exponential
        moments' ``wE``, None at the first node; ``wts`` the window's nodes ``p .. n-1``, ``w_new`` of the node ``n``,
        ``c1`` of ``T``), their defects, the fit, and ``(base + dbase, c1 + dc1, state)``
        (``dc1`` nonzero only while the new node is fitted, the first K steps). Each
        ``s_T^gamma`` is computed once (:meth:`.ScalarCorrection.powers_at`), the nodes' powers
        read as one block of ``S``."""
        corr = self._s_corr
        t0 = corr.t0
        s_T = T - t0
        if corr.folded:  # (c fixed: the run carries r = f - p, ScalarCorrection.fold)
            p_T, Ip_T = corr.folded_terms(s_T)
            return base + Ip_T, c1, ("folded", p_T)
        phi = corr.powers_at(T, s_T)
        rows = corr.S[self.p : n + 1].tolist()  # (the window's nodes, then node n)
        last = rows[k]
        U = corr.U
        K = corr.K
        e = [0.0] * K  # the defects e(gamma_k) at T (0 at gamma = 1)
        for i, (kk, exact, ga) in enumerate(corr.defect_rows):
            known = 0.0
            if wE is not None:  # (as a float: the same sum, the later arithmetic in floats)
                known += wE.dot(U[i]).item()
            for r in range(k):
                known += wts[r] * rows[r][i]
            e[kk] = exact * s_T**ga - (known + w_new * last[i] + c1 * phi[kk])
        if n < K:  # (fewer than K nodes: the new one is fitted too)
            m = corr.fit_count(n, s_T)
            dbase, dc1, state = corr.implicit(self, m, s_T, e)
            return base + dbase, c1 + dc1, ("implicit", *state)
        cd = corr.coefficients(corr.fit_count(n, s_T))
        dbase = 0.0
        for ek, ck in zip(e, cd, strict=True):
            dbase += ek * ck
        # the fit's values at t_(n-1), t_n and T (the estimate's shift):
        # S's rows, s itself at gamma = 1, phi at T
        prev = rows[k - 1]
        s0, s1 = float(self.t[n - 1]) - t0, self._s_t - t0
        v0 = v1 = v2 = 0.0
        for ck, col, p2 in zip(cd, corr.columns, phi, strict=True):
            v0 += ck * (s0 if col < 0 else prev[col])
            v1 += ck * (s1 if col < 0 else last[col])
            v2 += ck * p2
        return base + dbase, c1, ("explicit", v2 - v1, v1 - v0)

    def _history(
        self, n: int, T: float, h: float, yn: np.ndarray, fn: np.ndarray, j: int | None
    ) -> tuple[np.ndarray, np.ndarray, Any]:
        """What the step to ``T`` knows before ``f(T)``: ``base`` (the trapezoid rule without the
        ``f(T)`` term), ``pred`` (``f`` constant, ``f_n``, on the new interval) and ``c1`` (the
        weight of ``f(T)``, a float where one order serves every component). Per order: the
        exponential moments (one product with cached factors on a lattice step), the window's
        weights in scalar arithmetic (:func:`_moment_pair`; arrays for long direct windows) and
        one product with the window's ``f`` values."""
        one = self.one
        if not self.groups:  # every component of order 1
            return yn + (0.5 * h) * fn, yn + h * fn, 0.5 * h
        if self.one_mask is not None:
            return self._history_one_order_and_ones(n, T, h, yn, fn, j)
        whole = self.whole_group
        if whole is None:
            m = yn.size
            base = np.empty(m)
            c1 = np.empty(m)
            pred = np.empty(m)
            if one.size:
                c1[one] = 0.5 * h
                pred[one] = yn[one] + h * fn[one]
                base[one] = yn[one] + 0.5 * h * fn[one]
        p = self.p
        k = n - p  # window intervals before the new one
        # (at the first node the moments are all zero: +0.0 is added, and no factors are needed)
        wE = None if self.kernel is None or not n else self._factors(j, h, absorb=False)[2]
        zero = self.kernel is not None and not n
        rect = self.rect
        Fw = self.F[p : n + 1]
        window = self._window(T, n)
        for g, (a, idx, g1, g2) in enumerate(self.groups):
            ha = h**a
            m0_new = ha / g1
            m1_new = ha / g2
            w = _window_weights(k, a, self.gamma_a[g], m0_new, m1_new, rect, window)
            if whole is not None:
                b = w @ Fw + self.z0_groups[g]
                if wE is not None:
                    b += wE[g] @ self.U
                elif zero:
                    b += 0.0
                return b, b + (m0_new if rect else m1_new) * fn, m1_new
            b = w @ Fw[:, idx] + self.z0_groups[g]
            if wE is not None:
                b += (wE[g] @ self.U)[idx]
            elif zero:
                b += 0.0
            base[idx] = b
            pred[idx] = b + (m0_new if rect else m1_new) * fn[idx]
            c1[idx] = m1_new
        return base, pred, c1

    def _half_history(
        self,
        n: int,
        T: float,
        h: float,
        yn: np.ndarray,
        fn: np.ndarray,
        j: int | None,
        base: np.ndarray,
        pred: np.ndarray,
        c1: np.ndarray,
    ) -> None:
        """:meth:`_history`'s ``base``, ``pred`` and ``c1`` of the halves ``y`` of the orders
        ``1 + b`` in (1, 2), in place: ``y_n + h v0 + I^(1+b)[f~](T) - I^(1+b)[f~](t_n)``
        (module docstring, "Orders"): the window's weights of order ``1 + b``
        (:func:`_half_window_weights`), the exponential moments of ``v`` integrated over the step
        (:meth:`_half_factors`) and the new interval's moments."""
        p = self.p
        k = n - p
        window = self._window(T, n)
        short = k <= _SCALAR_WINDOW
        t_now = self._t_now
        if short:  # (seen from t_n, where the last interval ends)
            now: tuple = ((t_now - self.t[p + 1 : n + 1]).tolist(), None)
        else:
            now = (t_now - self.t[p:n], t_now - self.t[p + 1 : n + 1], None)
        wH = None if self.kernel is None or not n else self._half_factors(j, h)  # (no moments yet at n = 0)
        Fw = self.F[p : n + 1]
        z0 = self.sys.z0
        rect = self.rect
        for c, g, vcol in self.halves:
            ho = self.half_orders[g]
            assert ho is not None  # (every half's group has its order)
            ap, gap, gap1, gap2 = ho
            hap = h**ap
            m0_new, m1_new = hap / gap1, hap / gap2
            w = _half_window_weights(k, ap, gap, m0_new, m1_new, rect, window, now)
            b = float(yn[c]) + h * float(z0[vcol]) + float(np.dot(w, Fw[:, c]))
            if wH is not None:
                b += float(wH[g] @ self.U[:, c])
            base[c] = b
            c1[c] = m1_new
            pred[c] = b + (m0_new if rect else m1_new) * fn[c]

    def _window(self, T: float, n: int) -> tuple:
        """The window's intervals ``p..n-1`` seen from ``T``, as :func:`_window_weights` takes
        them: ``(near, length)`` lists for a short window, ``(far, near, length)`` arrays else."""
        p = self.p
        if n - p <= _SCALAR_WINDOW:
            return (T - self.t[p + 1 : n + 1]).tolist(), self.L[p:n].tolist()
        return T - self.t[p:n], T - self.t[p + 1 : n + 1], self.L[p:n]

    def _history_one_order_and_ones(
        self, n: int, T: float, h: float, yn: np.ndarray, fn: np.ndarray, j: int | None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`_history` of a system with one fractional order and order-1 components (the
        reduction of an order in (1, 2), a rebound): the fractional rule is evaluated on every
        component and the order-1 ones replaced by their local trapezoid (``np.where`` on a mask,
        no gather/scatter)."""
        a, _, g1, g2 = self.groups[0]
        p = self.p
        k = n - p
        ha = h**a
        m0_new = ha / g1
        m1_new = ha / g2
        rect = self.rect
        w = _window_weights(k, a, self.gamma_a[0], m0_new, m1_new, rect, self._window(T, n))
        known = w @ self.F[p : n + 1] + self.sys.z0
        if self.kernel is not None:  # (+0.0 at the first node, whose moments are all zero)
            known += self._factors(j, h, absorb=False)[2][0] @ self.U if n else 0.0
        mask = self.one_mask
        assert mask is not None  # (_history calls this only with the mask set)
        half = 0.5 * h
        base = np.where(mask, yn + half * fn, known)
        c1 = np.where(mask, half, m1_new)
        step = np.where(mask, half, m0_new) if rect else c1
        return base, base + step * fn, c1

    def _stiff_filter(
        self,
        T: float,
        y: np.ndarray,
        f: np.ndarray,
        c1: Any,
        c1_weighted: np.ndarray | None,
        est: np.ndarray,
    ) -> np.ndarray:
        """The error that a (weighted) defect ``est`` leaves in ``y``: ``(I - diag(c) J)^(-1) est``
        with ``c = c1_weighted = g_a W M1`` where every eigenvalue of ``J`` is real and <= 0 (the
        damped modes of the derivation, module docstring "Stiff modes"), else the step's own
        ``c = M1`` (an oscillating mode, as in the reduced form of an order in (1, 2), carries
        its errors on: measured 4x the tolerance on ``D^1.5 y = -y`` with the weighted filter);
        never more than ``|est|`` per component, so a growing mode is not amplified."""
        if self.jac is not None:
            J = np.atleast_2d(self.jac(T, y))
            self.stats.njev += 1
        else:
            J = numerical_jacobian(self.sys.fun, T, y, f, self.scale)
            self.stats.nfev += y.size
            self.stats.njev += 1
        c = c1
        if c1_weighted is not None:
            if y.size == 1:
                c = c1_weighted
            else:
                ev = np.linalg.eigvals(J)
                if np.all(np.abs(ev.imag) <= 1e-12 * np.max(np.abs(ev), initial=0.0)) and np.all(
                    ev.real <= 0
                ):
                    c = c1_weighted
        if y.size == 1:
            filtered = est / (1.0 - c * J[0, 0])
        else:
            c = np.full(y.size, c) if isinstance(c, float) else c
            filtered = np.linalg.solve(np.eye(y.size) - c[:, None] * J, est)
        return np.where(np.abs(filtered) < np.abs(est), filtered, est)

    def _secant_filter(
        self, dy: np.ndarray, df: np.ndarray, yn: np.ndarray, c1: np.ndarray, est: np.ndarray
    ) -> np.ndarray:
        """The filter of ``pi-trap`` for a scalar ``pece`` run, which has no Jacobian: ``J`` is
        replaced by the secant ``rho = df / dy`` of the last corrector pass,
        ``df = f(T, y) - f(T, y_used)`` against ``dy = y - y_used`` (in scalar arithmetic: the
        Rayleigh quotient of one component). Only a damping ``rho < 0`` reduces the estimate,
        by ``1 / (1 - c1 rho)``. Systems are not filtered: there the quotient of a non-normal
        ``J`` (the reduced form of an order in (1, 2) is one) can be negative for an undamped
        mode, which measured a larger error than the tolerance on ``D^1.5 y = -2 y``."""
        scale = float(np.ravel(self.atol)[0]) + self.rtol * abs(float(yn[0]))
        u = float(dy[0]) / scale
        uu = u * u
        if not (uu > 1e-24 * (float(yn[0]) / scale) ** 2 and math.isfinite(uu)):
            return est  # the corrector has converged to rounding: no secant information
        rho = u * (float(df[0]) / scale) / uu
        if not (rho < 0.0):
            return est
        return est / (1.0 - c1 * rho)

    def commit(self, step: _Step, absorb: bool = True) -> None:
        """Accept ``step``: its node joins the grid and, unless ``absorb`` is False (a run's
        last step, after which nothing reads the moments), the window's oldest intervals move
        into the exponential moments."""
        if step.lists is not None and (self._m_unrolled is not None or self._m_lone is not None):
            self._commit_lists(step, absorb)  # (a float path's step)
            return
        if self.correction is not None:  # (the power engine takes the same step)
            self.correction.commit(step)
        n = self._place_node(step)
        T, h, j = step.T, step.h, step.j
        usual = absorb and self.kernel is not None and n - self.p == 2 and h >= self.min_lag
        corr = self._s_corr if self.scalar else None
        if corr is not None and corr.state[6]:  # (stopped, "auto": the plain rule from here on)
            corr.state[6] = 2
            self._s_corr = corr = None
        if corr is not None and corr.folded:
            corr.folded_commit(T - corr.t0)
            corr = None  # (folded: the powers' values, sums and moments are read no more)
        fold = corr is not None and corr.fold_due(n - 1, T - corr.t0)
        if self.scalar:
            y = step.lists[0][0] if step.lists is not None else float(step.y[0])
            if corr is not None:  # (the node's powers and the fit's sums)
                corr.commit(n, T, step.f)
            self.L[n - 1] = h
            self.Z[n, 0] = y
            self.F[n, 0] = step.f
            jp, hp = self._s_j, self._s_h  # the interval before the new one
            self._s_fprev, self._s_h, self._s_j = self._s_f, h, j
            self._s_t, self._s_y, self._s_f = T, y, step.f
            if usual:
                U, tmp, f_pair = self._s_U, self._s_tmp, self.F[n - 2 : n, 0]
        else:
            self.L[n - 1] = h  # (the attempt's step length, Engine.step_length)
            lists = step.lists
            if lists is not None:  # (_attempt_small's step): its floats for the next one (_small_state)
                y_new, f_new, scale = lists
                self.Z[n] = y_new
                self.F[n] = step.f
                cached = self._m_state
                old = cached[1] if cached is not None and cached[0] == n - 1 else None
                fprev = old[1] if old is not None else self.F[n - 1].tolist()
                positive = _scales_positive(scale, self._m_kept)
                self._m_state = (n, (y_new, f_new, fprev, h, scale) if positive else None)
            else:
                self.Z[n] = step.y
                self.F[n] = step.f
            if usual:
                jp = int(self.J[n - 2])
                jp, hp = (None if jp == _OFF_LATTICE else jp), float(self.L[n - 2])
                U, f_pair = self.U, self.F[n - 2 : n]
                tmp = self._u_tmp
                if tmp.shape != U.shape:
                    tmp = self._u_tmp = np.empty(U.shape)
        if usual:
            # the usual commit: interval p = n - 2 leaves the window; with the moments read at
            # t_(n-1), U <- e^(-lam h) (U + A0 f_p + A1 f_(p+1)) (as :meth:`_absorb`)
            cache = self._factor_cache
            fac = cache.get(j)  # type: ignore[arg-type]  # (j = None is never a key)
            if fac is None:
                fac = self._factors(j, h)
            fac_p = cache.get(jp)  # type: ignore[arg-type]
            if fac_p is None:
                fac_p = self._factors(jp, hp)
            np.dot(fac_p[1], f_pair, out=tmp)  # A0 f_p + A1 f_(p+1)
            U += tmp
            U *= fac[3][0] if self.scalar else self._wide_decay(j, fac[0])
            if corr is not None:  # (the powers' moments: the same update, row by row)
                corr.absorb_usual(fac_p[1], fac[3][0], n)
            self.p = n - 1
            if fold:
                corr.fold(self)  # type: ignore[union-attr]  # (fold: corr is not None)
            return
        if self.kernel is not None and absorb:
            E = self._factors(step.j, step.h)[0]
            self.U *= E  # the moments now at t_n
            if corr is not None:  # (the powers' moments too)
                corr.U *= E[:, 0]
            self._absorb_window(E)
        if fold:
            corr.fold(self)  # type: ignore[union-attr]

    def grow(self) -> None:
        """Double the node arrays (``t``, ``L``, ``J``, ``Z``, ``F``), full with node ``n``: room
        for node ``n + 1`` (:meth:`commit`, and the compiled one-component loop's calls)."""
        n = self.n + 1
        cap = 2 * n
        for name in ("t", "L", "J"):
            old = getattr(self, name)
            new = np.empty(cap, dtype=old.dtype)
            new[:n] = old[:n]
            setattr(self, name, new)
        for name in ("Z", "F"):
            old = getattr(self, name)
            new = np.empty((cap, old.shape[1]))
            new[:n] = old[:n]
            setattr(self, name, new)

    def absorb_window(self, j: int | None, h: float) -> None:
        """The end of :meth:`commit`'s other case after the compiled one-component loop took
        its first part (the node, ``U <- e^(-lam h) U``; :data:`.adaptive_scalar.ABSORB`): the
        window's intervals older than ``min_lag`` into the moments (the newest step's lattice
        index ``j`` and length ``h``: its decay), and the window narrowed where still longer than
        :data:`_WINDOW_MAX`."""
        self._absorb_window(self._factors(j, h)[0])

    def _absorb_window(self, E_last: np.ndarray) -> None:
        """The window's intervals older than ``min_lag`` into the moments (:meth:`_absorb`, the
        newest step's decay ``E_last``), then the window narrowed where still longer than
        :data:`_WINDOW_MAX` (every commit's case other than the usual one)."""
        self._absorb(E_last)
        if self.n - self.p > _WINDOW_MAX:
            self._narrow_window()

    def _place_node(self, step: _Step) -> int:
        """The accepted step's node ``n = self.n + 1`` on the grid (the arrays grown where
        full): its time, lattice index and the clock; returns ``n`` (both commits)."""
        n = self.n + 1
        if n == self.t.size:
            self.grow()
        T, h, j = step.T, step.h, step.j
        self.t[n] = T
        self.J[n - 1] = _OFF_LATTICE if j is None else j
        self.n = n
        if j is None:  # (an off-lattice step ends at the clock's time: step_length)
            self.clock = 0.0
        else:  # (a lattice step moves the moments by h = exp(j q): the clock's offset after it)
            self.clock = clock_step(self._t_now, self.clock, h)[1]
        self._t_now = T
        return n

    def _commit_lists(self, step: _Step, absorb: bool) -> None:
        """:meth:`commit` of a float-path step of a system of order-1 components and at most one
        fractional group (:func:`_unrolled_small`'s runs) or of a lone half
        (:meth:`_attempt_lone_half`; neither has a starting correction): the same node arrays,
        state and moments, with the usual commit's products written without the general path's
        branches."""
        n = self._place_node(step)
        h, j = step.h, step.j
        self.L[n - 1] = h
        y_new, f_new, scale = step.lists  # type: ignore[misc]  # (commit calls this with lists)
        self.Z[n] = y_new
        self.F[n] = step.f
        cached = self._m_state  # (the node's floats for the next step, _small_state)
        old = cached[1] if cached is not None and cached[0] == n - 1 else None
        fprev = old[1] if old is not None else self.F[n - 1].tolist()
        kept = self._m_kept  # (a half's v is not asked: _scales_positive)
        positive = min(scale) > 0.0 if kept is None else _scales_positive(scale, kept)
        self._m_state = (n, (y_new, f_new, fprev, h, scale) if positive else None)
        if self.kernel is None or not absorb:
            return
        if n - self.p == 2 and h >= self.min_lag:
            # the usual commit (as :meth:`commit`): U <- e^(-lam h) (U + A0 f_p + A1 f_(p+1))
            cache = self._factor_cache
            fac = cache.get(j)  # type: ignore[arg-type]  # (j = None is never a key)
            if fac is None:
                fac = self._factors(j, h)
            last = self._m_last  # (node n - 1's factors, where this commit took it the usual way)
            if last is not None and last[0] == n - 1 and last[1] is self._factor_cache:
                fac_p = last[2]
            else:
                jp = int(self.J[n - 2])
                fac_p = cache.get(jp)
                if fac_p is None:
                    fac_p = self._factors(None if jp == _OFF_LATTICE else jp, float(self.L[n - 2]))
            self._m_last = (n, self._factor_cache, fac)
            U, tmp = self.U, self._u_tmp
            if tmp.shape != U.shape:
                tmp = self._u_tmp = np.empty(U.shape)
            fac_p[1].dot(self.F[n - 2 : n], out=tmp)  # A0 f_p + A1 f_(p+1) (as np.dot)
            U += tmp
            wide = self._wide_cache.get(j)  # type: ignore[arg-type]
            U *= self._wide_decay(j, fac[0]) if wide is None else wide
            self.p = n - 1
            return
        self._m_last = None  # (the kernel may widen: _narrow_window)
        E = self._factors(j, h)[0]
        self.U *= E  # the moments now at t_n
        self._absorb_window(E)

    def _quiet_small(
        self,
        ctrl: PIController,
        h: float,
        stop: float,
        t_end: float,
        h_max: float,
        marked: list | None,
        g_old: list[float],
        atol: np.ndarray,
    ) -> tuple[float, list[float], _Step | None]:
        """:func:`solve_adaptive`'s loop over the quiet steps of an unrolled run (the numpy
        path's :func:`_unrolled_small`, no compiled loop; its events, if any, each a marked
        component, ``marked``), from the proposed length ``h``: each the step the loop would
        attempt (``target``) and, accepted with no event's value at or across zero, committed as
        the loop would (:meth:`_commit_lists`), the next length the controller's, in the
        generated loop of the run's ``kinds`` (:func:`_quiet_source`). Returns the proposal, the
        events' values at the last node and the step for the loop to take on: a rejected one,
        one where an event may have a root or one that ends at ``stop`` or ``t_end`` (attempted,
        not committed), or None where the next step is not the usual one (a landing, off the
        lattice, the window not the last interval alone, a scale 0)."""
        quiet = getattr(self._m_unrolled, "quiet", None)  # (_unrolled_small's loop)
        n = self.n  # (attempt's choice of the unrolled step)
        k = n - self.p
        if quiet is None or not (k == 1 or (k and self._m_any_window)) or not self.per_unit_step:
            return h, g_old, None
        cached = self._m_state
        state = cached[1] if cached is not None and cached[0] == n else self._small_state()
        if state is None:
            return h, g_old, None
        return quiet(self, ctrl, h, stop, t_end, h_max, marked, g_old, atol, state, self._m_consts)

    def _quiet_target(self, h: float, stop: float, h_max: float) -> tuple[float, int, float, float] | None:
        """:func:`solve_adaptive`'s ``target`` for the quiet loops (:meth:`_quiet_lone`,
        :meth:`_quiet_scalar`), in its order: the lattice step nearest to ``h`` on the history
        clock as ``(T, j, h_j, the clock's offset after it)``, or None where the loop's own
        target is another (a landing on ``stop``, a length not finite, a snap off the lattice)."""
        t = self._t_now
        if (t + 1.05 * h >= stop and stop - t <= h_max) or not (h > 0.0 and h < math.inf):
            return None
        j, hj = capped_lattice_step(h, self.lattice_q, h_max)
        T, offset = clock_step(t, self.clock, hj)
        if abs(offset) > LATTICE_SLACK * hj or T >= stop:
            return None
        return T, j, hj, offset

    def _quiet_node(self, T: float, j: int, hj: float, offset: float) -> int:
        """:meth:`_place_node` of a quiet loop's lattice step (:meth:`_quiet_target`'s ``T``,
        ``j``, ``h_j`` and clock offset) and its length ``L``: returns the new node ``n``."""
        n = self.n + 1
        if n == self.t.size:
            self.grow()
        self.t[n] = T
        self.J[n - 1] = j
        self.n = n
        self.clock = offset  # (clock_step's of this step, as _place_node's)
        self._t_now = T
        self.L[n - 1] = hj
        return n

    def _quiet_lone(
        self, ctrl: PIController, h: float, stop: float, h_max: float
    ) -> tuple[float, _Step | None]:
        """:meth:`_quiet_small` of a lone half (:meth:`_attempt_lone_half`; no events): from the
        proposed length ``h``, each step the loop would attempt (``target``'s lattice step) and,
        accepted, committed as the loop would (the usual commit written out, the others by
        :meth:`_commit_lists`), the next length the controller's. Returns the proposal and a
        rejected step for the loop to take on, or None where the next step is not the usual one
        (a landing, a snap off the lattice, the window not the last interval alone, a scale 0)."""
        quiet_target, place, lone_step, accept = (
            self._quiet_target,
            self._quiet_node,
            self._lone_step,
            ctrl.accept,
        )
        atol_v, rtol = self._m_lone[-1], self.rtol  # type: ignore[index]
        U, tmp = self.U, self._u_tmp
        jp = int(self.J[self.n - 1]) if self.n else _OFF_LATTICE  # (the last interval's lattice index)
        while True:
            n = self.n
            cached = self._m_state
            if self.p != n - 1 or cached is None or cached[0] != n or cached[1] is None:
                return h, None  # (not the usual window, or the node's floats not held)
            target = quiet_target(h, stop, h_max)
            if target is None:
                return h, None
            T, j, hj, offset = target
            yn, fn, f_last, hprev, scale = cached[1]
            values = lone_step(T, j, hj, yn, fn, fn if f_last is None else f_last, hprev, scale)
            y, yv, u, _, s_new, err, ok = values
            if not ok or err > 1.0:  # (the loop's norm: inf where not finite)
                return h, self._lone_as_step(T, j, hj, values)
            factors = self._factor_cache
            fac_p, wide = factors.get(jp), self._wide_cache.get(j)
            if wide is None and j in factors:  # (this run's first step of length h_j)
                wide = self._wide_decay(j, factors[j][0])
            if fac_p is None or wide is None or not hj >= self.min_lag or tmp.shape != U.shape:
                self._commit_lists(self._lone_as_step(T, j, hj, values), True)  # (its other cases)
                U, tmp = self.U, self._u_tmp
            else:  # the usual commit: _place_node, then _commit_lists' usual case
                n = place(T, j, hj, offset)
                Z, F = self.Z, self.F
                Z[n, 0] = y  # (element by element: the row's list is dearer)
                Z[n, 1] = yv
                F[n, 0] = F[n, 1] = u
                y_new, f_new = [y, yv], [u, u]
                scale = [s_new, atol_v + rtol * abs(yv)]
                self._m_state = (n, (y_new, f_new, fn, hj, scale) if s_new > 0.0 else None)
                fac_p[1].dot(F[n - 2 : n], out=tmp)  # A0 f_p + A1 f_(p+1)
                U += tmp
                U *= wide
                self.p = n - 1
            jp = j
            h = min(accept(hj, err), h_max)

    def _quiet_scalar(
        self, ctrl: PIController, h: float, stop: float, h_max: float
    ) -> tuple[float, _Step | None]:
        """:meth:`_quiet_lone` of a one-component run's float path (:meth:`_scalar_values`, no
        starting correction, no events, no compiled loop): from the proposed length ``h``, each
        step the loop would attempt (``target``'s lattice step) and, accepted, committed as the
        loop would (:meth:`commit`'s usual case written out, its others by :meth:`commit`), the
        next length the controller's. Returns the proposal and a rejected step for the loop to
        take on, or None where the next step is not the usual one (a landing, a snap off the
        lattice, the window not the last interval alone, a correction)."""
        quiet_target, place, values, accept = (
            self._quiet_target,
            self._quiet_node,
            self._scalar_values,
            ctrl.accept,
        )
        if self.lattice_q is None or self.kernel is None or self._s_corr is not None:
            return h, None
        held = None  # (the arrays and caches a commit other than the usual one may replace)
        while True:
            n = self.n
            if self.p != n - 1:
                return h, None  # (not the usual window)
            target = quiet_target(h, stop, h_max)
            if target is None:
                return h, None
            T, j, hj, offset = target
            y, f, est, ok, err = values(T, j, hj)
            if not ok or err > 1.0:  # (the loop's norm: inf where not finite)
                return h, _Step(T, hj, None, f, est, ok, j, err, ([y], [f], []))
            if held is None:
                held = U, tmp, min_lag = self._s_U, self._s_tmp, self.min_lag
            factors = self._factor_cache
            fac, fac_p = factors.get(j), factors.get(self._s_j)  # type: ignore[arg-type]
            if fac is None or fac_p is None or not hj >= min_lag or n + 1 == self.t.size:
                self.commit(_Step(T, hj, None, f, est, ok, j, err, ([y], [f], [])))  # (its other cases)
                held = None
            else:  # the usual commit: _place_node, then commit's scalar usual case
                n = place(T, j, hj, offset)  # (the arrays not full: above)
                F = self.F
                self.Z[n, 0] = y
                F[n, 0] = f
                self._s_fprev, self._s_h, self._s_j = self._s_f, hj, j
                self._s_t, self._s_y, self._s_f = T, y, f
                fac_p[1].dot(F[n - 2 : n, 0], out=tmp)  # A0 f_p + A1 f_(p+1) (np.dot, its call less dear)
                U += tmp
                U *= fac[3][0]
                self.p = n - 1
            h = min(accept(hj, err), h_max)

    def _quiet_corrected(
        self, ctrl: PIController, h: float, stop: float, h_max: float
    ) -> tuple[float, _Step | None]:
        """:meth:`_quiet_scalar` of a run with the starting correction
        (:class:`.starting_correction.ScalarCorrection`) once its fit is explicit (``n >= K``) or
        folded: each step the loop would attempt and, accepted, committed as the loop would
        (:meth:`commit`'s usual case written out with the correction's part, the node's powers
        and sums and the powers' moments, or a folded run's ``p`` at the node; its other cases,
        a fold and a stop of ``"auto"`` by :meth:`commit`), the next length the controller's.
        Returns as :meth:`_quiet_scalar`, and where the correction stopped (the plain run's
        loop takes on) or its fit would still take the new node (the first K steps)."""
        quiet_target, place, values, accept = (
            self._quiet_target,
            self._quiet_node,
            self._scalar_values,
            ctrl.accept,
        )
        if self.lattice_q is None or self.kernel is None:
            return h, None
        held = None  # (the arrays and caches a commit other than the usual one may replace)
        while True:
            n = self.n
            corr = self._s_corr
            if self.p != n - 1 or corr is None or not (corr.folded or n >= corr.K):
                return h, None  # (not the usual window, the correction stopped, or implicit)
            target = quiet_target(h, stop, h_max)
            if target is None:
                return h, None
            T, j, hj, offset = target
            y, f, est, ok, err = values(T, j, hj)
            if not ok or err > 1.0:  # (the loop's norm: inf where not finite)
                return h, _Step(T, hj, None, f, est, ok, j, err, ([y], [f], []))
            if held is None:
                held = U, tmp, min_lag = self._s_U, self._s_tmp, self.min_lag
            factors = self._factor_cache
            fac, fac_p = factors.get(j), factors.get(self._s_j)  # type: ignore[arg-type]
            folded = corr.folded
            s_T = T - corr.t0
            if (
                fac is None
                or fac_p is None
                or not hj >= min_lag
                or n + 1 == self.t.size
                or corr.state[6]
                or (not folded and corr.fold_due(n, s_T))
            ):
                self.commit(_Step(T, hj, None, f, est, ok, j, err, ([y], [f], [])))  # (its other cases)
                held = None
            else:  # the usual commit: _place_node, the correction's part, commit's scalar usual case
                n = place(T, j, hj, offset)  # (the arrays not full: above)
                if folded:
                    corr.folded_commit(s_T)
                else:
                    corr.commit(n, T, f)
                F = self.F
                self.Z[n, 0] = y
                F[n, 0] = f
                self._s_fprev, self._s_h, self._s_j = self._s_f, hj, j
                self._s_t, self._s_y, self._s_f = T, y, f
                fac_p[1].dot(F[n - 2 : n, 0], out=tmp)  # A0 f_p + A1 f_(p+1)
                U += tmp
                E = fac[3][0]
                U *= E
                if not folded:  # (the powers' moments: the same update, row by row)
                    corr.absorb_usual(fac_p[1], E, n)
                self.p = n - 1
            h = min(accept(hj, err), h_max)

    def _wide_decay(self, j: int | None, E: np.ndarray) -> np.ndarray:
        """``E = e^(-lam h)`` (a column, :meth:`_factors`) repeated over the columns of ``U``, as a
        C-contiguous array: ``U *= E`` then forms the same products ``U_lc E_l`` as with the
        column, which numpy broadcasts row by row (inner loops of length ``m``, several times
        slower for a system of a few components). Kept per lattice index, this run's only (its
        width is the run's)."""
        m = self.U.shape[1]
        if m == 1:
            return E
        if j is not None:
            hit = self._wide_cache.get(j)
            if hit is not None:
                return hit
        wide = E.repeat(m, axis=1)  # (np.repeat's, without its wrapper)
        if j is not None and len(self._wide_cache) < _FACTOR_CACHE:
            self._wide_cache[j] = wide
        return wide

    def _narrow_window(self) -> None:
        """Shorten ``min_lag`` so that the exact window keeps about ``_WINDOW_MAX / 2`` intervals
        (steps far below ``min_lag``, as towards a blow-up, would otherwise make every step cost
        ``O(window)``). The kernel gains nodes on the same lattice above its old range
        (:meth:`.SOEKernel.covering`); their moments start at zero, which is exact to the kernel's
        tolerance: every absorbed interval lies at least the old ``min_lag`` behind, where the new
        nodes' terms are below ``tol e^-8`` (:mod:`.soe`)."""
        kernel = self.kernel
        assert kernel is not None
        n = self.n
        self.min_lag = float(self.t[n] - self.t[n - _WINDOW_MAX // 2])
        wider = kernel.covering(min_lag=self.min_lag)
        if wider.size > kernel.size:
            U = np.zeros((wider.size, self.U.shape[1]))
            U[: kernel.size] = self.U
            self.U = U
            if self.scalar:
                self._s_U = U[:, 0]
                self._s_tmp = np.empty(U.shape[0])
                if self._s_corr is not None:
                    self._s_corr.widen(wider.size)
            self.kernel = wider
            self.soe_w = [soe_weights(wider, a) for a, *_ in self.groups]
            # (the wider kernel's rows: the process's caches for it, bound at the next lookup)
            self._factor_cache, self._flat_cache, self._rows_bound = {}, {}, False
            self._half_cache = {}
            self._wide_cache = {}
            self._off_factors = None
        self._absorb(None)

    def _absorb(self, E_last: np.ndarray | None) -> None:
        """Move intervals older than ``min_lag`` into the exponential moments (held at ``t_n``):
        ``U_l += e^(-lam_l (t_n - t_(p+1))) int_p e^(-lam_l (t_(p+1) - s)) f(s) ds`` (``f`` linear on
        the interval; constant at its left end for ``pi-rect``), the decay of the usual one
        (``p + 1 = n - 1``) being ``E_last``, the newest step's."""
        kernel = self.kernel
        assert kernel is not None  # commit calls this only when the SOE history is in use
        t, n, p = self.t, self.n, self.p
        t_now = t[n]
        while n - p >= 2 and t_now - t[p + 1] >= self.min_lag:
            jp = int(self.J[p])
            A = self._factors(None if jp == _OFF_LATTICE else jp, float(self.L[p]))[1]
            add = A @ self.F[p : p + 2]
            decay = (
                E_last
                if p + 2 == n and E_last is not None
                else np.exp(kernel.lam * (t[p + 1] - t_now))[:, None]
            )
            add *= decay
            self.U += add
            corr = self._s_corr
            if corr is not None and not corr.folded:  # (the powers' moments: the same interval)
                corr.absorb_interval(A, decay[:, 0], p)
            p += 1
        self.p = p


# ---------------------------------------------------------------------------- driver ---
#: whether :func:`solve_adaptive` takes the numpy path's quiet steps of an unrolled run in
#: :meth:`_Engine._quiet_small`, those of a lone half in :meth:`_Engine._quiet_lone` and those of a
#: one-component run in :meth:`_Engine._quiet_scalar` (False: in its own loop, step by step; the
#: same run)
QUIET_STEPS = True

#: the default of ``starting_correction`` (:func:`fode.solve`): ``True``, ``False`` or ``"auto"``
#: (on for the ``pece`` and ``pi-trap`` runs of one order in (0, 1), with the stop test of
#: :data:`.starting_correction.STOP_REL` on one-component ``pece`` runs; :mod:`.starting_correction`)
STARTING_CORRECTION: bool | str = False


def _kernel_tolerance(rtol: float, atol: np.ndarray, z0: np.ndarray) -> float:
    """:func:`.soe.run_kernel_tolerance` of the run (its SOE kernel's accuracy), remembered for
    the last few ``(rtol, atol, z0)`` of at most :data:`_SMALL_SYSTEM` components: a pure function
    of these values, whose numpy calls on a few elements cost more than the lookup."""
    if atol.size > _SMALL_SYSTEM or z0.size > _SMALL_SYSTEM:
        return run_kernel_tolerance(rtol, atol, z0)
    return _kernel_tolerance_of(rtol, tuple(atol.tolist()), tuple(z0.tolist()))


@functools.lru_cache(maxsize=64)
def _kernel_tolerance_of(rtol: float, atol: tuple[float, ...], z0: tuple[float, ...]) -> float:
    return run_kernel_tolerance(rtol, np.array(atol, dtype=float), np.array(z0, dtype=float))


def _check_t_eval(t_eval: npt.ArrayLike | None, t0: float, t_end: float) -> np.ndarray | None:
    if t_eval is None:
        return None
    try:
        te = np.asarray(t_eval, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"t_eval must be a 1-D array of times in t_span, got {t_eval!r}") from None
    if te.ndim != 1 or te.size == 0:
        raise ValueError(f"t_eval must be a non-empty 1-D array of times, got shape {te.shape}")
    if not np.all(np.isfinite(te)):
        raise ValueError("t_eval must hold finite times")
    if te[0] < t0 or te[-1] > t_end or np.any(te < t0) or np.any(te > t_end):
        raise ValueError(
            f"t_eval must lie within t_span = ({t0:g}, {t_end:g}), got values in [{te.min():g}, {te.max():g}]"
        )
    if np.any(np.diff(te) <= 0):
        raise ValueError("t_eval must be sorted in strictly increasing order")
    return te


def _check_step_arg(value: Any, name: str, span: float, allow_inf: bool) -> float | None:
    if value is None:
        return None
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a positive number, got {value!r}") from None
    if not (v > 0) or (not allow_inf and not math.isfinite(v)) or math.isnan(v):
        raise ValueError(
            f"{name} must be a positive {'number' if allow_inf else 'finite number'}, got {value!r}"
        )
    if name == "first_step" and v > span:
        raise ValueError(f"first_step must not exceed the span t_end - t0 = {span:g}, got {v!r}")
    return v


def solve_adaptive(
    prob: CaputoProblem,
    method: str,
    *,
    rtol: float | None = None,
    atol: npt.ArrayLike | None = None,
    first_step: float | None = None,
    max_step: float | None = math.inf,
    t_eval: npt.ArrayLike | None = None,
    events: Callable[..., Any] | Sequence[Callable[..., Any]] | None = None,
    history: str = "soe",
    **options: Any,
) -> FodeResult:
    """Adaptive run of ``method`` (see the module docstring); called by :func:`fode.solve`.

    ``history`` is ``"soe"`` (default: exact window plus exponential sums) or ``"direct"``
    (exact sums over every interval, ``O(n)`` per step; for checks)."""
    if method not in ADAPTIVE_METHODS:  # pragma: no cover - fode.solve checks first
        raise ValueError(
            f"method must be one of {', '.join(ADAPTIVE_METHODS)} for an adaptive run, got {method!r}"
        )
    t0, t_end = prob.t0, prob.t_end
    span = t_end - t0
    rtol = DEFAULT_RTOL if rtol is None else rtol
    atol = DEFAULT_ATOL if atol is None else atol
    # (fode.solve's one check of the tolerances: the rules of every face, y0 the scale of a pure
    # absolute tolerance; then the span)
    rtol, atol_n = validate_tolerances(rtol, atol, prob.n, y_scale=prob.y0[0])
    check_adaptive_span(t0, t_end)
    first_step = _check_step_arg(first_step, "first_step", span, allow_inf=False)
    step_cap = _check_step_arg(math.inf if max_step is None else max_step, "max_step", span, allow_inf=True)
    assert step_cap is not None  # (given a number, _check_step_arg returns a float or raises)
    te = _check_t_eval(t_eval, t0, t_end)
    jac = options.pop("jac", None)
    if jac is not None and not callable(jac):
        raise ValueError("jac must be a callable jac(t, y) returning an (n, n) array, or None")
    newton_tol = float(options.pop("newton_tol", 1e-12))
    if not (0 < newton_tol < 1e-2):
        raise ValueError(f"newton_tol must be in (0, 1e-2), got {newton_tol!r}")
    mu = options.pop("corrector_iterations", MAX_CORRECTIONS)
    if isinstance(mu, bool) or int(mu) != mu or mu < 1:
        raise ValueError(f"corrector_iterations must be an integer >= 1, got {mu!r}")
    correct = options.pop("starting_correction", STARTING_CORRECTION)
    if not (isinstance(correct, bool) or (isinstance(correct, str) and correct == "auto")):
        raise ValueError(f"starting_correction must be True, False or 'auto', got {correct!r}")
    # (one order in (0, 1) for every component, in floats; asked only where the option is not False)
    orders = prob.alpha.tolist() if correct is not False else []
    applies = method in ("pece", "pi-trap") and bool(orders) and 0.0 < orders[0] < 1.0
    applies = applies and all(a == orders[0] for a in orders)
    auto = correct == "auto"
    if auto:  # (on wherever it applies; on the float path with the stop test)
        correct = applies
    elif correct and not applies:
        raise ValueError(
            "starting_correction applies to adaptive pece and pi-trap runs whose components all "
            f"have one order in (0, 1); got method {method!r}, orders {prob.alpha.tolist()}"
        )
    if options:  # pragma: no cover - fode.solve checks the option names
        raise ValueError(f"unknown option(s) {', '.join(sorted(options))}")

    system = _Reduced(prob, jac)
    atol_z = np.concatenate([atol_n, atol_n[system.high]]) if system.high.size else atol_n
    specs = prepare_events(events)
    n = prob.n
    f0u, failed = start_value(prob, method, specs)
    if failed is not None:
        return failed
    eng = _Engine(
        system,
        method,
        system.lift(f0u, system.z0),
        newton_tol=newton_tol,
        corrector_iterations=int(mu),
        history=history,
        span=span,
        soe_tol=_kernel_tolerance(rtol, atol_z, system.z0),
        rtol=rtol,
        atol=atol_z,
    )
    eng.set_start(t0)
    eng.stats.nfev += 1
    if correct and eng.scalar:  # (one component, pece: the float path and its compiled loop)
        from .starting_correction import ScalarCorrection

        eng._s_corr = ScalarCorrection(eng, stop=auto)
    elif correct:  # (pi-trap and systems: the array path)
        from .starting_correction import StartingCorrection

        eng.correction = StartingCorrection(eng, _Engine, span, rtol)
        # (none of the float paths: their attempts and quiet loops know no correction)
        eng.scalar = eng.small = False
        eng._m_unrolled = eng._m_lone = None
    a_min = min(system.alpha.tolist())
    k_order = 1.0 if method == "pi-rect" else 2.0
    ctrl = PIController(k_order)
    # the compiled loop of a one-component or small pece run (the fast extra; None: this loop
    # takes every step)
    fast = (_scalar_kernels.scalar_pece_loop if eng.scalar else _small_kernels.small_pece_loop)(eng, specs)

    # landing times: t_eval (after t0) and t_end
    stops = [t_end] if te is None else sorted(set(float(v) for v in te[te > t0]) | {t_end})
    si = 0
    out_t: list[float] = []
    out_y: list[np.ndarray] = []
    if te is not None and te[0] == t0:
        out_t.append(t0)
        out_y.append(prob.y0[0].copy())
    t_events: list[list[float]] = []
    y_events: list[list[np.ndarray]] = []
    g_old: list[float] = []
    directions: list = []
    components: list[int | None] | None = None
    if specs:
        t_events = [[] for _ in specs]
        y_events = [[] for _ in specs]
        g_old = [g(t0, prob.y0[0].copy()) for g in specs]
        directions = [g.direction for g in specs]
        components = _marked_components(specs, g_old, prob.y0[0])
    all_marked = components is not None and None not in components
    whole_state = system.m == n  # (the user's y is the reduced state: no slice for the events)
    # (the numpy path's unrolled run, its events marked ones: its quiet steps in _Engine._quiet_small)
    quiet = QUIET_STEPS and eng._m_unrolled is not None and fast is None and (not specs or all_marked)
    lone = QUIET_STEPS and eng._m_lone is not None and fast is None and not specs  # (_Engine._quiet_lone)
    h_max = min(step_cap, span)

    def norm(step: _Step) -> float:
        if not step.ok:
            return math.inf
        if step.err is not None:
            return step.err
        return error_norm(step.est, eng.y_now, step.y, rtol, atol_z)

    lattice_q = eng.lattice_q
    atol_m = atol_z  # (on_lattice's: already a float array of shape (m,))

    def target(h: float, snap: bool = True) -> tuple[float, int | None, float | None]:
        """The end time of a step of proposed length ``h``: the next landing time if within 5 %,
        else the end of the lattice step nearest to ``h`` on the history clock (module
        docstring, "History"), the step's lattice index and its length ``exp(j q)`` (both None
        off the lattice: the engine's :meth:`_Engine.step_length`)."""
        t = eng.t_now
        stop = stops[si]
        if t + 1.05 * h >= stop and stop - t <= h_max:
            return stop, None, None
        if not snap:
            return t + h, None, None
        if lattice_q is None or not (h > 0.0 and h < math.inf):
            return t + h, None, None
        j, hj = capped_lattice_step(h, lattice_q, h_max)
        T, offset = clock_step(t, eng.clock, hj)
        if abs(offset) > LATTICE_SLACK * hj and not on_lattice(offset, hj, eng.Z, eng.L, eng.n, atol_m, rtol):
            return T, None, None  # (the rounding of T matters: the step's own factors)
        return T, j, hj

    status, message = 0, "The solver successfully reached the end of the integration interval."
    nrejected = 0
    # ---- first step: trial steps with the h^(2 a) start law
    h_min = min_step(t0)
    if first_step is not None:
        h_guess = first_step
    else:
        guess = None
        if system.m <= _SMALL_SYSTEM:  # (a few components: atol + rtol |z0| in floats)
            z0_list = system.z0.tolist()
            scale = [a + rtol * abs(z) for a, z in zip(atol_z.tolist(), z0_list, strict=True)]
            guess = first_step_guess_floats(eng.F[0].tolist(), scale, a_min, span)
        if guess is None:
            guess = first_step_guess(eng.F[0], atol_z + rtol * np.abs(system.z0), a_min, span)
        h_guess = min(max(guess, h_min * 4), h_max)

    def trial(h: float, snap: bool = True) -> tuple[float, _Step]:
        step = eng.attempt(*target(h, snap))
        return norm(step), step

    # (one errstate for the run: the first step's trials overflow; attempt() sets none)
    h_next: float | None = None  # set by the controller after the first (pending) step
    streak: list[tuple[float, float]] = []  # (h, err) of the rejections of the current step
    ran = False  # (the compiled loop took the first step and the quiet steps after it)
    if fast is not None:  # (the compiled loop takes the landings, on t_end alone with events)
        fast.end = t_end
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        if first_step is None and not specs and fast is not None:
            # the compiled loop's first step: the same trials, in its call (or none taken)
            h_next, rej = fast.first(eng, ctrl, h_guess, stops[si], streak, h_max, 2 * a_min, h_min)
            ran = fast.steps > 0
            nrejected += rej
        if ran:
            pending = None
        elif first_step is not None:
            err, step = trial(first_step, snap=False)
            pending = (step, err) if err <= 1 else None
            if pending is None:
                nrejected += 1
                h, step, rej, err = select_first_step(
                    trial,
                    ctrl.reject(first_step, err),
                    exponent=2 * a_min,
                    h_max=h_max,
                    h_min=h_min,
                    measured=bool(eng.halves),
                )
                nrejected += rej
                pending = None if h is None else (step, err)
        else:
            h, step, rej, err = select_first_step(
                trial, h_guess, exponent=2 * a_min, h_max=h_max, h_min=h_min, measured=bool(eng.halves)
            )
            nrejected += rej
            pending = None if h is None else (step, err)
        if pending is None and not ran:
            status = -1
            message = (
                f"no first step could meet the tolerance: the step fell below the minimum "
                f"{min_step(t0):.3g} at t = {t0:.10g}"
            )
            # the start law: the first step's error falls like (h / span)^(2 a) only
            floor_err = (min_step(t0) / span) ** (2.0 * a_min)
            if floor_err > 1e-2 * rtol:
                message += (
                    f". alpha = {a_min:g} is too small for an adaptive run at rtol = {rtol:g}: the start of "
                    f"a Caputo solution behaves like (t - t0)^alpha, so the first step's relative error falls "
                    f"only like (h / span)^(2 alpha), which is still {floor_err:.2g} at the smallest step "
                    f"h = {min_step(t0):.3g} (orders need about alpha > log(1/rtol) / (2 log(span / h)) = "
                    f"{math.log(1.0 / rtol) / (2.0 * math.log(span / min_step(t0))):.2g} and more); use a "
                    f"uniform grid (h or n_steps) or a larger order"
                )
        jump_by = -math.inf  # end of the shortest step seen to straddle a jump (controlled per step up to it)
        while status == 0:
            if pending is not None:
                step, err = pending
                pending = None
            else:
                # the first pass always takes the pending first step, which sets h_next
                assert h_next is not None
                quiet_step: _Step | None = None  # (a step the quiet steps leave to the loop)
                landed = False
                if ran:  # (the first step's call took the quiet steps after it)
                    ran = False
                    landed = fast.reason == _small_kernels.LANDED  # type: ignore[union-attr]
                elif fast is not None and eng.per_unit_step:  # quiet steps compiled, up to this one
                    h_next, rejected = fast.run(eng, ctrl, h_next, stops[si], streak, h_max)
                    nrejected += rejected
                    if fast.steps and specs:
                        g_old = [g(eng.t_now, eng.y_now[:n].copy()) for g in specs]
                    landed = fast.reason == _small_kernels.LANDED
                if landed:  # (the loop took the landing on stops[si] and committed it)
                    T = eng.t_now
                    if te is not None and (si < len(stops) - 1 or T in te):
                        out_t.append(T)
                        out_y.append(eng.y_now[:n].copy())
                    si += 1
                    if si == len(stops):
                        break
                    continue
                elif lone and not streak and eng.per_unit_step:  # (a lone half's, the numpy path's)
                    h_next, quiet_step = eng._quiet_lone(ctrl, h_next, stops[si], h_max)
                elif QUIET_STEPS and eng.scalar and not (specs or streak) and eng.per_unit_step:
                    quiet_loop = eng._quiet_scalar if eng._s_corr is None else eng._quiet_corrected
                    h_next, quiet_step = quiet_loop(ctrl, h_next, stops[si], h_max)  # (fast is None)
                elif quiet and not streak and eng.per_unit_step:  # (the numpy path's quiet steps)
                    h_next, g_old, quiet_step = eng._quiet_small(
                        ctrl, h_next, stops[si], t_end, h_max, components if specs else None, g_old, atol_m
                    )
                step = eng.attempt(*target(h_next)) if quiet_step is None else quiet_step
                err = step.err if step.err is not None and step.ok else norm(step)
                if err > 1.0:
                    t = eng.t_now
                    nrejected += 1
                    streak.append((step.h, err))
                    if _not_smooth(streak):
                        # a jump inside [t, t + h]: error per step until the run has passed it
                        eng.per_unit_step = False
                        jump_by = t + step.h
                    # across a jump the per-step estimate falls like h^a_min only
                    h_next = ctrl.reject(step.h, err, None if eng.per_unit_step else a_min)
                    if h_next < min_step(t):
                        status = -1
                        why = (
                            "the solution or its error estimate is not finite"
                            if not math.isfinite(err)
                            else "the error estimate stays above the tolerance"
                        )
                        message = (
                            f"step size fell below the minimum {min_step(t):.3g} at t = {t:.10g} ({why}: "
                            f"a finite-time blow-up or a singularity); the {eng.n} steps before it are kept"
                        )
                    continue
            # accepted
            if streak:
                streak.clear()
            if step.T >= jump_by:
                eng.per_unit_step = True
            if specs:
                if components is not None and step.lists is not None:
                    # (the float path's y: a marked event's value read from it, without a call)
                    if all_marked:
                        y_list = step.lists[0]
                        g_new = [y_list[i] for i in components]  # type: ignore[index]  # (all_marked: ints)
                    else:
                        g_new = _event_values(specs, components, step, step.lists[0], whole_state, n)
                else:
                    yu = step.y if whole_state else step.y[:n]
                    g_new = [g(step.T, yu) for g in specs]
                for a, b in zip(g_old, g_new, strict=True):
                    if not a * b > 0.0:  # a zero or a sign change (or an underflow): find_crossings decides
                        hits = find_crossings(directions, g_old, g_new, first_step=eng.n == 0)
                        break
                else:
                    hits = []
                if hits:
                    t_old, y_old = eng.t_now, eng.y_now.copy()
                    stop = _events_in_step(eng, specs, hits, t_old, step, y_old, g_old, n, t_events, y_events)
                    if stop is not None:
                        s_stop, step_stop = stop
                        if step_stop is not None:  # (the run's last step: no later one reads the moments)
                            eng.commit(step_stop, absorb=False)
                        status, message = 1, "A termination event occurred."
                        break
                g_old = g_new
            # (the run's last step, at t_end, leaves the moments as they are: no later step reads them)
            eng.commit(step, absorb=step.T != t_end)
            h_next = min(ctrl.accept(step.h, err), h_max)
            if step.T == stops[si]:
                if te is not None and (si < len(stops) - 1 or step.T in te):
                    out_t.append(step.T)
                    out_y.append(step.y[:n].copy())
                si += 1
                if si == len(stops):
                    break
    if te is None:
        t_out = eng.t[: eng.n + 1].copy()
        y_out = np.ascontiguousarray(eng.Z[: eng.n + 1, :n].T)
    else:
        t_out = np.array(out_t)
        y_out = np.array(out_y).reshape(-1, n).T.copy()
    return FodeResult(
        t=t_out,
        y=y_out,
        status=status,
        message=message,
        nfev=eng.stats.nfev,
        njev=eng.stats.njev,
        nsteps=eng.n,
        nrejected=nrejected,
        t_events=[np.array(v) for v in t_events] if specs else None,
        y_events=[np.array(v).reshape(-1, n) for v in y_events] if specs else None,
        method=method,
        alpha=prob.alpha,
    )


def _marked_components(
    specs: list[EventSpec], g_start: list[float], y0: np.ndarray
) -> list[int | None] | None:
    """Per event, the component ``i`` of ``y`` that it is marked to be
    (:data:`~.kernels.adaptive_small.EVENT_COMPONENT`: ``g(t, y) == y[i]``, as the compiled loops
    read it) where its value ``g_start`` at the start is exactly ``y0[i]``, else None; None where
    no event is so marked."""
    out: list[int | None] = []
    for spec, value in zip(specs, g_start, strict=True):
        i = getattr(spec.fun, EVENT_COMPONENT, None)
        if isinstance(i, (int, np.integer)) and 0 <= i < y0.size and value == float(y0[i]):
            out.append(int(i))
        else:
            out.append(None)
    return out if any(i is not None for i in out) else None


def _event_values(
    specs: list[EventSpec], components: list[int | None], step: _Step, y: list, whole_state: bool, n: int
) -> list[float]:
    """The events' values at the end of an accepted float-path step (``y`` its state as floats):
    a marked one's component of ``y`` (:func:`_marked_components`; the value its function returns,
    without the call), the others by their function."""
    yu = None
    out = []
    for g, i in zip(specs, components, strict=True):
        if i is None:
            if yu is None:
                yu = step.y if whole_state else step.y[:n]
            out.append(g(step.T, yu))
        else:
            out.append(y[i])
    return out


def _events_in_step(
    eng: _Engine,
    specs: list[EventSpec],
    hits: list[tuple[int, str]],
    t_old: float,
    step: _Step,
    y_old: np.ndarray,
    g_old: list[float],
    n: int,
    t_events: list[list[float]],
    y_events: list[list[np.ndarray]],
) -> tuple[float, _Step | None] | None:
    """Locate this step's roots by re-taking it with shortened lengths; record them in time order.
    Returns ``(s, step_to_commit)`` for a terminal event (``None`` for a stop at ``t_old``), else None."""
    h = step.h
    cache: dict[float, _Step] = {h: step}

    def state(s: float) -> _Step:
        if s not in cache:
            cache[s] = eng.attempt(t_old + s) if s < h else step
        return cache[s]

    def g_at(s: float, i: int) -> float:
        st = state(s)
        return specs[i](st.T, st.y[:n])

    def at(s: float) -> tuple[float, np.ndarray]:
        if s == 0.0:
            return t_old, y_old[:n].copy()
        st = state(s)
        return st.T, st.y[:n].copy()

    found = record_events(locate_in_step(hits, g_old, g_at, h, t_old), specs, at, t_events, y_events)
    if found is None:
        return None
    return found[0], (None if found[0] == 0.0 else state(found[0]))
