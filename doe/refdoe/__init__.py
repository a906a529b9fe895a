"""refdoe: design of experiments and response-surface analysis (usable without refdem)."""
from refdoe.data import load_table, list_tables

__all__ = ["load_table", "list_tables"]
