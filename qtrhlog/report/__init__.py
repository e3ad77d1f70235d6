"""Reports: figures (matplotlib, Agg) and documents (HTML, metrics.json, summary.md) from result records.

This package never recomputes analysis: everything it shows comes from the records the pipeline
(:mod:`qtrhlog.pipeline`) produced. matplotlib is imported only here.
"""
