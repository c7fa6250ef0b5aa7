"""Reports of lifelong sequences: figures (matplotlib, object API) and a Markdown summary."""
