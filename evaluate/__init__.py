"""evaluate/: MedErr and Acc_pi/6 in the paper's terms, tables, plots and prediction.

- ``metrics``: the errors, Table 1's layout and the authors' convention; ``paper_tables``:
  Tables 1-6 with their K and alpha; ``reference``: the random and image-independent guesses;
- ``evaluator``: ``bindelta eval`` and ``compare``; ``report``: a run's report beside the
  references; ``plots``: the figures; ``predict``: a pose from one image.
"""
