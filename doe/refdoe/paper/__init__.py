"""The reproduction of the black-soil paper's statistics from its own tables (see
:func:`refdoe.reproduce.reproduce_paper`).  One module per part of the paper."""
