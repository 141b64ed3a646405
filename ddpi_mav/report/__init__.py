"""Flight reports: metrics from flight logs (metrics.py), figures (plots.py), report.md/metrics.json (report.py)."""
