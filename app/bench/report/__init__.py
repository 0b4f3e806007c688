"""The battery's report: statistics per experiment and method, figures, ``report.md``."""

from __future__ import annotations

from app.bench.report.markdown import write_report as write_report
from app.bench.report.stats import MethodStats as MethodStats
from app.bench.report.stats import summarize as summarize
