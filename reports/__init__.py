"""Reports: figures, snapshots and HTML pages."""
