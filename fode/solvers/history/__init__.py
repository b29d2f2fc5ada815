"""The stored history of the Volterra sums, one idea per module.

* :mod:`.fft` -- uniform grids: the online FFT splitting of Hairer, Lubich and Schlichte
  (:class:`~.fft.OnlineConvolution`), used by the uniform driver of :func:`fode.solve`;
* :mod:`.soe` -- the sum-of-exponentials approximation of the kernel ``x^(a-1)/Gamma(a)``
  (nodes, weights, exponential moments), used by the adaptive loop and the stepper;
* :mod:`.lattice_table` -- the absorb factors of every step on the adaptive loop's step lattice
  as one table over the products ``lam_l h_j = e^((8 l + j) q)`` (:class:`~.lattice_table.LatticeTable`),
  read by the Python and the compiled adaptive loops;
* :mod:`.memory` -- non-uniform grids: an exact window plus the SOE for the far past, with a
  lower terminal per column (:class:`~.memory.CaputoMemory`, the stepper's memory).
"""
