"""Timings of both models (``pps3 bench``)."""
