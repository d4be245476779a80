"""Dataset statistics, annotator agreement and figures (paper Table 1 and plots); reads files and core only.

Modules: ``inputs`` (a dataset folder read once, votes checked), ``table1``, ``agreement``
(consistency, Fleiss' kappa, Krippendorff's alpha, annotators against the majority, Dawid–Skene),
``figures``, ``report`` (``cocotasks stats``), ``table_formats`` (Table 1 as CSV, Markdown, LaTeX),
``show`` / ``drawing`` (figures of images, ``cocotasks show``, over core's ``task_view``). The class-prior
table lives in core (:mod:`cocotasks.class_priors`), shared with the pick-best-class baseline.
"""
