"""fode.reproduce: the paper's figures and tables and the sections of ``fode report``.

Not library API: these modules run the studies behind the README's reproduction table and
write PNG/CSV/JSON/Markdown into a folder.

* :mod:`~fode.reproduce.rebound`: single-contact rebounds and the paper's Fig. 2;
* :mod:`~fode.reproduce.scenes`: the multiparticle scenes of the paper's Figs. 3-7;
* :mod:`~fode.reproduce.verification`: the verification suite behind ``fode verify``;
* :mod:`~fode.reproduce.work_precision`: the solver benchmarks' section of ``fode report`` and the
  tables ``fode bench`` prints;
* :mod:`~fode.reproduce.table`: the one reproduction table (README, report, docs).

The library never imports this package (a test reads the sources).
"""
