"""Benchmarks: ``python -m headless.bench [NAME …]`` prints Markdown tables and writes JSON.

Each benchmark module defines ``NAME``, ``DESCRIPTION`` and ``run(args) -> list of tables``,
where a table is ``{"title": str, "columns": [str], "rows": [[value]]}``.
"""
