"""``inkface bench ...``: benchmarks that print their figures as JSON."""
