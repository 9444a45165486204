"""DuckDB queries over the lake (.sql files) and the runner that executes them."""
