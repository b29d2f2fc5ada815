"""Fast history sums on a uniform grid: ``H_n = sum_{j<n} K_{n-j} f_j`` filled online.

The values ``f_j`` arrive one step at a time (each depends on ``H_j``), so the convolution
cannot be taken in one FFT. The splitting of Hairer, Lubich and Schlichte (1985), used in
Garrappa's FDE12, does it in ``O(N log^2 N)``: pairs ``(j, n)`` in the same small block of
``block`` steps are summed directly as ``f_j`` arrives; a pair in the left and right halves
of an aligned block of ``2s`` steps is added by one FFT convolution of the left half, at the
moment the left half is complete (the step ``q = s * odd``). Every pair is summed exactly
once, and ``H_n`` is complete when step ``n`` needs it.

Several kernels can share one stream of ``f`` (PECE needs the rectangle and the trapezoid
kernels of the same history), and every kernel has one column per component (orders may
differ by component).
"""

from __future__ import annotations

import numpy as np
import scipy.fft

__all__ = ["OnlineConvolution"]

_FFT_CACHE_MAX_LEVEL = 1 << 14  # cache kernel spectra of levels up to this size


class OnlineConvolution:
    r"""Online discrete convolution :math:`H_n = \sum_{j<n} K_{n-j} f_j` of several kernels
    with one growing sequence.

    Use: for ``n = 0, 1, ...``: ``h = conv.current(n)`` (complete once
    :math:`f_0, \dots, f_{n-1}` are pushed), then ``conv.push(n, f_n)``.

    The history is kept *complete*: when :math:`f_j` is pushed it is folded at once into the
    rows :math:`j+1, \dots` of its own block (:math:`H_n \mathrel{+}= K_{n-j} f_j`), and a
    finished block into the later blocks by the level sums. So ``H[:, n]`` is the whole sum as
    soon as :math:`f_{n-1}` is pushed, and stays so for every earlier ``n`` (:meth:`total`); a
    step reads one row and does no reduction. Storage is step-major (``H_rows[n]`` is one
    contiguous row of all kernels and components); :attr:`H` and :attr:`K` are kernel-major
    views of it.

    Parameters
    ----------
    kernels : array_like, shape (n_kernels, N + 1, n)
        ``kernels[k, m, i]`` is :math:`K_m` of kernel ``k`` for component ``i``.
    block : int, optional
        Size (a power of two) of the blocks summed directly, default 32.

    Raises
    ------
    ValueError
        If ``block`` is not a positive power of two.

    Examples
    --------
    Two random kernels against the direct sums (the FFT levels start at ``block = 4``):

    >>> import numpy as np
    >>> from fode.solvers.history.fft import OnlineConvolution
    >>> rng = np.random.default_rng(0)
    >>> N = 100
    >>> K, f = rng.random((2, N + 1, 1)), rng.random((N + 1, 1))
    >>> conv = OnlineConvolution(K, block=4)
    >>> out = []
    >>> for n in range(N + 1):
    ...     out.append(conv.current(n)[:, 0])
    ...     conv.push(n, f[n])
    >>> ref = [[sum(K[k, n - j, 0] * f[j, 0] for j in range(n)) for k in range(2)] for n in range(N + 1)]
    >>> bool(np.max(np.abs(np.array(out) - ref)) < 1e-12)
    True
    """

    def __init__(self, kernels: np.ndarray, block: int = 32):
        if block <= 0 or block & (block - 1):
            raise ValueError("block must be a power of two")
        kernels = np.asarray(kernels, dtype=float)
        nk, n_total, n = kernels.shape
        # step-major storage (N + 1, n_kernels, n); no copy when the caller built it that way
        self.K_rows = np.ascontiguousarray(kernels.transpose(1, 0, 2))
        #: kernel-major view ``(n_kernels, N + 1, n)`` of the kernels
        self.K = self.K_rows.transpose(1, 0, 2)
        self.N = n_total - 1
        self.block = block
        #: step-major history ``(N + 1, n_kernels, n)``; ``H`` is its kernel-major view
        self.H_rows = np.zeros((n_total, nk, n))
        #: the pushed values (zero where not pushed yet)
        self.F = np.zeros((n_total + block, n))
        self._spectra: dict[tuple[int, int], np.ndarray] = {}

    @property
    def H(self) -> np.ndarray:
        """History ``(n_kernels, N + 1, n)`` (a view: adding to it changes the history)."""
        return self.H_rows.transpose(1, 0, 2)

    def current(self, n: int) -> np.ndarray:
        """:math:`H_n` for every kernel, shape ``(n_kernels, n_components)`` (a copy).

        Parameters
        ----------
        n : int
            Step; complete once :math:`f_0, \\dots, f_{n-1}` are pushed.

        Returns
        -------
        ndarray
        """
        return self.H_rows[n].copy()

    def total(self, n: int) -> np.ndarray:
        """The complete sum at any ``n <= (last pushed) + 1`` (a read-only view of the history).

        Parameters
        ----------
        n : int
            Step.

        Returns
        -------
        ndarray, shape (n_kernels, n_components)
            Read-only.
        """
        out = self.H_rows[n].view()
        out.flags.writeable = False
        return out

    def push(self, j: int, f_j: np.ndarray) -> None:
        """Record ``f_j`` and fold it into the history of the later steps of its block; at the
        end of a block, add the completed blocks to the far history.

        Parameters
        ----------
        j : int
            Its step (pushed in order, ``0, 1, ...``).
        f_j : ndarray, shape (n_components,)
            The value.
        """
        self.F[j] = f_j
        q = j + 1
        end = min(j - j % self.block + self.block, self.N + 1)
        if q < end:
            self.H_rows[q:end] += self.K_rows[1 : end - j] * f_j
        if q % self.block == 0:
            self.close_block(q)

    def close_block(self, q: int) -> None:
        """``f_0 .. f_{q-1}`` are in ``F`` and ``q`` ends a block: add the level this completes.

        Parameters
        ----------
        q : int
            A multiple of ``block``.
        """
        if q <= self.N:
            s = self.block
            while (q // s) % 2 == 0:
                s *= 2
            self._add_level(q, s)

    def _add_level(self, q: int, s: int) -> None:
        """Add the block ``f[q-s:q]`` to ``H[q:q+m]`` (``m <= s``) by FFT convolution.

        Only the middle ``m`` values of the linear convolution with ``K[0:s+m]`` are needed, so
        a circular convolution of length ``s + m`` is enough (no wrap-around reaches them).
        Kernels are convolved one at a time and the spectra of large levels are not kept, so
        temporary memory stays near ``4 s`` floats per component.
        """
        stop = min(q + s, self.N + 1)
        m = stop - q
        if m * s <= 4096 or m <= 8:  # a few outputs: direct sums are cheaper than an FFT
            lags = np.arange(q, stop)[:, None] - np.arange(q - s, q)[None, :]  # (m, s)
            block = self.F[q - s : q]
            H = self.H
            for k in range(self.K.shape[0]):
                H[k, q:stop] += np.einsum("msc,sc->mc", self.K[k][lags], block)
            return
        nfft = scipy.fft.next_fast_len(s + m, real=True)
        fs = scipy.fft.rfft(self.F[q - s : q], n=nfft, axis=0)
        key = (s, nfft)
        cached = self._spectra.get(key)
        H = self.H
        for k in range(self.K.shape[0]):
            if cached is not None:
                spectrum = cached[k]
            else:
                spectrum = scipy.fft.rfft(self.K[k, : s + m], n=nfft, axis=0)
            conv = scipy.fft.irfft(spectrum * fs, n=nfft, axis=0)
            H[k, q:stop] += conv[s : s + m]
        if cached is None and s <= _FFT_CACHE_MAX_LEVEL:
            self._spectra[key] = scipy.fft.rfft(self.K[:, : s + m], n=nfft, axis=1)
