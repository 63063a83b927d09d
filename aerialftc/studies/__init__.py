"""Reproducible studies of the thesis: each module runs a set of flights and writes tables and
figures (``aerialftc study NAME``). :mod:`aerialftc.studies.chatter` is Ch 4.5 (and Ch 3.4.5)."""
