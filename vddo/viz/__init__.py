"""Visualisation: matplotlib figures and meshcat (live and recorded HTML)."""
