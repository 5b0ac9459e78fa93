"""Gains files and the search for the best gains at a given margin (``gustguard tune``)."""
