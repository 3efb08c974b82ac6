"""Tables and plots; they only read run folders.

``make_report`` (``uid report``) turns many run folders into the paper's tables and figures;
``collect_summaries``, ``write_summary_csv`` and ``plot_learning_curves`` are the small pieces.
"""

from uidil.reports.plots import plot_learning_curves
from uidil.reports.report import make_report
from uidil.reports.tables import collect_summaries, write_summary_csv

__all__ = ["collect_summaries", "make_report", "plot_learning_curves", "write_summary_csv"]
