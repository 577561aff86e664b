"""Plots and HTML reports for engineers."""
