"""Label analysis in SQL: the ``*.sql`` files of this folder and what runs them.

Public API: ``runner.run_query(lake, name, params) -> pyarrow.Table``,
``runner.run_sql(lake, sql)``, ``catalog.list_queries()``, ``output.to_wide``,
``plots.write_plots``, ``report.write_report``; ``connection.connect(lake)``.
See docs/queries.md.
"""
