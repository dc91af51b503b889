"""Section VI of the paper as a pipeline: run the experiments, analyse the results, render the report.

- :mod:`~rldt_course.section_vi.config`: what the experiments are (the paper's numbers, the sizes,
  the agents and their constants, such as R-MAX's M, and the kick tables);
- :mod:`~rldt_course.section_vi.run`: run them, one CSV per trial on disk (a rerun resumes);
- :mod:`~rldt_course.section_vi.analyse`: the numbers, from the results and the kick tables;
- :mod:`~rldt_course.section_vi.claims`: the paper's claims checked against those numbers, and the
  measured reasons where they differ;
- :mod:`~rldt_course.section_vi.render`: the Markdown and the figures, from the numbers alone;
- :mod:`~rldt_course.section_vi.gridworld`: the same three stages on the Fig. 2 gridworld.

:func:`rldt_course.report.reproduce` (``python -m rldt_course reproduce``) runs the stages in
order; notebook 8 calls the same functions one experiment at a time.
"""
