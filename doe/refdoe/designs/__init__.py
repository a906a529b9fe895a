"""Experimental designs in coded units (pandas DataFrames, one row per run)."""
from refdoe.designs.box_behnken import box_behnken
from refdoe.designs.central_composite import central_composite, rotatable_alpha
from refdoe.designs.factorial import fractional_factorial, full_factorial
from refdoe.designs.plackett_burman import dummy_columns, plackett_burman
from refdoe.designs.runs import add_centre_points, randomise, randomize, replicate

__all__ = ["box_behnken", "central_composite", "rotatable_alpha", "fractional_factorial",
           "full_factorial", "plackett_burman", "dummy_columns", "add_centre_points",
           "randomise", "randomize", "replicate"]
