"""One kernel source, two ways to run it: plain Python (the reference) or numba-compiled.

:func:`compiled_rhs` decides whether a run may use the compiled kernels: numba is enabled (not
switched off by ``FODE_NO_NUMBA``) and ``fun`` is a numba function that compiles for
``float64[::1](float64, float64[::1])`` (a float64 array of the shape of ``y``).
"""

from __future__ import annotations

import hashlib
import os
import sys
import types
from collections.abc import Callable
from typing import Any

from ..problem import CHECKED_FUN

__all__ = [
    "NO_NUMBA_VARIABLE",
    "Kernel",
    "cache_key",
    "compiled_rhs",
    "dependency_files",
    "numba_enabled",
    "rhs_type",
    "signature",
    "steps_signature",
]

#: environment variable: set to anything but ``""`` or ``"0"`` to force the pure-numpy path
NO_NUMBA_VARIABLE = "FODE_NO_NUMBA"

#: signature of a compiled ``fun(t, y)``
RHS_SIGNATURE = "float64[::1](float64, float64[::1])"


def numba_enabled() -> bool:
    """True when numba can be imported and ``FODE_NO_NUMBA`` does not switch it off."""
    if os.environ.get(NO_NUMBA_VARIABLE, "") not in ("", "0"):
        return False
    if sys.modules.get("numba") is not None:  # (imported: no import statement to run; a blocked
        return True  # import, sys.modules["numba"] = None, falls through to ImportError below)
    try:
        import numba  # noqa: F401
    except ImportError:
        return False
    return True


def rhs_type(types: Any) -> Any:
    """The numba type of a compiled ``fun(t, y)`` (:data:`RHS_SIGNATURE`), as a kernel argument."""
    return types.FunctionType(types.float64[::1](types.float64, types.float64[::1]))


#: element types of :func:`steps_signature`'s codes, and the array layouts after them
_SCALARS = {"i8": "int64", "i4": "int32", "f8": "float64", "b1": "boolean"}
_LAYOUTS: dict[str, Callable[[Any], Any]] = {
    "": lambda t: t,
    "[:]": lambda t: t[:],
    "[::1]": lambda t: t[::1],
    "[:,:]": lambda t: t[:, :],
    "[:,::1]": lambda t: t[:, ::1],
}


def _type_of(types: Any, code: str) -> Any:
    """The numba type of one argument code (see :func:`steps_signature`; ``rhs``: a compiled
    ``fun``)."""
    if code == "rhs":
        return rhs_type(types)
    scalar = getattr(types, _SCALARS[code[:2]])
    if code[2:] == "x2":
        return types.UniTuple(scalar, 2)
    return _LAYOUTS[code[2:]](scalar)


def _check_codes(codes: list[str], name: str) -> None:
    for code in codes:
        if code != "rhs" and (code[:2] not in _SCALARS or (code[2:] not in _LAYOUTS and code[2:] != "x2")):
            raise ValueError(f"{name}: unknown argument code {code!r}")


def signature(result: str, args: str) -> Callable[[Any], Any]:
    """The numba signature (built from the ``types`` module on first compilation) of a small
    kernel, from the codes of :func:`steps_signature` (and ``rhs``, a compiled ``fun``):
    ``result`` one code, several (a tuple) or ``"void"``, ``args`` one code per argument.

    >>> from fode.solvers.kernels.jit import signature
    >>> build = signature("f8 b1", "rhs f8 f8[::1]")  # (float, bool) of (fun, float, array)
    """
    outs, codes = result.split(), args.split()
    _check_codes(codes + ([] if result == "void" else outs), "signature")

    def build(types: Any) -> Any:
        if result == "void":
            ret = types.void
        elif len(outs) == 1:
            ret = _type_of(types, outs[0])
        else:
            ret = types.Tuple(tuple(_type_of(types, c) for c in outs))
        return ret(*[_type_of(types, code) for code in codes])

    return build


def steps_signature(spec: str) -> Callable[[Any], Any]:
    """The numba signature (built from the ``types`` module on first compilation) of a time-loop
    kernel ``(code, n) = kernel(fun, start, stop, *args)``: ``fun`` a compiled right-hand side,
    ``start``/``stop`` int64, and ``args`` given by ``spec``, one code per argument: an element
    type (``i8``, ``i4``, ``f8``, ``b1``) and a layout (none: a scalar; ``x2``: a pair;
    ``[:]``, ``[::1]``, ``[:,:]``, ``[:,::1]``: arrays)."""
    codes = spec.split()
    _check_codes(codes, "steps_signature")

    def build(types: Any) -> Any:
        args = [_type_of(types, code) for code in codes]
        return types.Tuple((types.int64, types.int64))(rhs_type(types), types.int64, types.int64, *args)

    return build


# kept on the dispatcher: its _CompiledRhs, or False where it does not compile for RHS_SIGNATURE
# (a failed compilation is not retried)
_ATTRIBUTE = "_fode_compiled_rhs"


def compiled_rhs(fun: Callable, n: int = 1) -> Any:
    """The numba function behind ``fun`` (unwrapping the value check of
    :func:`fode.solvers.problem.checked_rhs`, :data:`~fode.solvers.problem.CHECKED_FUN`) when the
    compiled kernels may run it, else ``None``.

    ``None`` unless numba is already imported (fode never imports it for a plain ``fun``),
    :func:`numba_enabled` holds, the function is a numba dispatcher and it compiles for
    ``float64[::1](float64, float64[::1])``. ``n`` (the number of components) is checked by the
    kernels at every evaluation; it is here for the callers' symmetry.
    """
    if "numba" not in sys.modules or not numba_enabled():
        return None
    found = getattr(fun, _ATTRIBUTE, None)  # (a dispatcher seen before: its verdict, without the imports)
    if found is not None and type(fun).__name__ in ("CPUDispatcher", "Dispatcher"):
        return found or None
    from numba.core.dispatcher import Dispatcher

    inner = fun if isinstance(fun, Dispatcher) else getattr(fun, CHECKED_FUN, None)
    if not isinstance(inner, Dispatcher):
        return None
    found = getattr(inner, _ATTRIBUTE, None)
    if found is None:
        found = _CompiledRhs(inner) if _fits(inner) else False
        setattr(inner, _ATTRIBUTE, found)
    return found or None


def _fits(dispatcher: Any) -> bool:
    """Whether ``dispatcher`` has (or compiles) the overload ``RHS_SIGNATURE``, its return type
    included."""
    from numba.core import types as nbtypes

    try:
        dispatcher.compile(RHS_SIGNATURE)
    except Exception:  # noqa: BLE001 - a typing error, or explicit signatures that disable
        # compilation: the overload below decides; a fun that does not fit takes the numpy path,
        # which calls it from Python and shows its own errors there
        pass
    found = dispatcher.overloads.get((nbtypes.float64, nbtypes.float64[::1]))
    return found is not None and found.signature.return_type == nbtypes.float64[::1]


def _CompiledRhs(dispatcher: Any) -> Any:
    """A numba ``fun`` compiled for ``RHS_SIGNATURE``, handed to the kernels by the address of its
    compiled wrapper (numba's wrapper-address protocol: a kernel call then costs microseconds,
    where passing the dispatcher itself makes numba look the function up at every call).
    Calling it from Python calls the dispatcher (the reference kernels do)."""
    from numba.core import types as nbtypes
    from numba.experimental.function_type import WrapperAddressProtocol, _get_wrapper_address

    class CompiledRhs(WrapperAddressProtocol):
        def __init__(self, dispatcher: Any):
            self.dispatcher = dispatcher
            self._sig = nbtypes.float64[::1](nbtypes.float64, nbtypes.float64[::1])
            self._address = _get_wrapper_address(dispatcher, self._sig)

        def __wrapper_address__(self) -> int:
            return self._address

        def signature(self) -> Any:
            return self._sig

        def __call__(self, t: float, y: Any) -> Any:
            return self.dispatcher(t, y)

    return CompiledRhs(dispatcher)


#: every kernel's source function -> its :class:`Kernel` (the callees a compiled kernel finds)
_KERNELS: dict[Callable, Kernel] = {}


class Kernel:
    """A kernel function written in the numba-compatible subset of Python.

    ``kernel.py(...)`` runs the source as plain Python (the reference); ``kernel(...)`` runs it
    compiled by ``numba.njit(signature, cache=True)``, built on the first call (the on-disk cache
    makes later processes load it instead of compiling). numba's cache checks only the kernel's
    own source file, so the compiled function's qualified name carries :func:`cache_key`, a
    digest of the other files and the constants its code comes from: an edit of a kernel it
    calls (inlined or not) compiles it anew instead of loading stale code.

    Parameters
    ----------
    py : callable
        The source function.
    signature : callable
        ``signature(numba.types)`` returning the numba signature (built lazily: numba is
        imported only when the compiled kernel is first wanted).
    calls : dict, optional
        Global names of ``py`` that are other kernels, beyond those found by themselves: every
        global name of ``py`` whose value is the source of a :class:`Kernel` (registered when
        that kernel is made) is called compiled in the compiled version.
    inline : bool, optional
        Compile with ``inline="always"`` (numba inlines it into its callers): for the small
        kernels a time loop calls in every step, so that factoring them out costs no time.
    """

    def __init__(
        self,
        py: Callable,
        signature: Callable[[Any], Any],
        calls: dict[str, Kernel] | None = None,
        inline: bool = False,
    ):
        self.py = py
        self._inline = inline
        self._signature = signature
        self._calls = calls or {}
        self._compiled: Callable | None = None
        self.__doc__ = py.__doc__
        self.__name__ = py.__name__
        _KERNELS[py] = self

    def compiled(self) -> Callable:
        """The numba-compiled function (compiled, or loaded from the cache, on first use)."""
        if self._compiled is None:
            import numba

            py = self.py
            calls = self.callees()
            scope = dict(py.__globals__)  # the same code over globals in which the callees are compiled
            scope.update({name: k.compiled() for name, k in calls.items()})
            source = types.FunctionType(py.__code__, scope, py.__name__, py.__defaults__)
            source.__qualname__ = f"{py.__qualname__}_{cache_key(self)}"  # (numba's cache key)
            source.__module__ = py.__module__
            options: dict[str, Any] = {"cache": True}
            if self._inline:
                options["inline"] = "always"
            self._compiled = numba.njit(self._signature(numba.types), **options)(source)
        return self._compiled

    def callees(self) -> dict[str, Kernel]:
        """The kernels this one calls, by global name: every global of its source that is the
        source of a :class:`Kernel`, and ``calls``."""
        py = self.py
        found = {
            name: _KERNELS[g]
            for name in py.__code__.co_names
            if isinstance(g := py.__globals__.get(name), types.FunctionType) and g in _KERNELS
        }
        found.update(self._calls)
        return found

    def __call__(self, *args: Any) -> Any:
        return self.compiled()(*args)


def _closure(kernel: Kernel) -> list[Kernel]:
    """``kernel`` and every kernel it calls, directly or through others."""
    seen: dict[int, Kernel] = {}
    todo = [kernel]
    while todo:
        k = todo.pop()
        if id(k) not in seen:
            seen[id(k)] = k
            todo.extend(k.callees().values())
    return list(seen.values())


def dependency_files(kernel: Kernel) -> list[str]:
    """The source files of the kernels ``kernel`` calls (directly or through others) other than
    its own, sorted: the files numba's cache does not check for it."""
    own = kernel.py.__code__.co_filename
    return sorted({k.py.__code__.co_filename for k in _closure(kernel)} - {own})


def _constant(value: Any) -> str | None:
    """A stable text of a global that numba compiles in as a constant (a number, a string, a
    tuple of them, a numpy scalar or array), or None for anything else (functions, modules)."""
    if isinstance(value, (bool, int, float, complex, str, bytes)):
        return repr(value)
    if isinstance(value, tuple):
        parts = [_constant(v) for v in value]
        return None if None in parts else f"({', '.join(parts)})"  # type: ignore[arg-type]
    dtype = getattr(value, "dtype", None)
    if dtype is not None and hasattr(value, "tobytes") and hasattr(value, "shape"):
        return f"{dtype.str}{tuple(value.shape)}:{value.tobytes().hex()}"
    return None


def cache_key(kernel: Kernel) -> str:
    """A digest (12 hex digits) of what the compiled ``kernel`` is made of beyond its own source
    file, which numba's on-disk cache checks alone: the text of :func:`dependency_files` (the
    kernels it calls, inlined or not, e.g. ``implicit``'s loops call ``flmm``, ``pitrap`` and
    ``levels``) and the values of the global constants that it and they read (numba compiles
    them in; e.g. the state slots ``adaptive_scalar`` imports from ``adaptive_small``).
    :class:`Kernel` puts it in the compiled function's name, so that a change there compiles
    the kernel anew."""
    digest = hashlib.sha1()
    for path in dependency_files(kernel):
        try:
            with open(path, "rb") as fh:
                digest.update(fh.read())
        except OSError:  # pragma: no cover - no source file (a zip): its functions' code instead
            for k in _closure(kernel):
                if k.py.__code__.co_filename == path:
                    digest.update(k.py.__code__.co_code)
                    digest.update(repr(k.py.__code__.co_consts).encode())
    constants = set()
    for k in _closure(kernel):
        for name in k.py.__code__.co_names:
            text = _constant(k.py.__globals__.get(name))
            if text is not None:
                constants.add(f"{k.py.__module__}.{k.py.__qualname__}:{name}={text}")
    for line in sorted(constants):
        digest.update(line.encode())
    return digest.hexdigest()[:12]
