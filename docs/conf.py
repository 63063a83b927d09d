"""Sphinx configuration of the aerialftc docs: ``python -m sphinx -W -b html docs docs/_build``."""

project = "aerialftc"
author = "aerialftc contributors"
extensions = ["sphinx.ext.autodoc", "numpydoc", "myst_parser"]
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
exclude_patterns = ["_build", "tutorials/*.py"]
root_doc = "index"
html_theme = "alabaster"
html_title = "aerialftc"
autodoc_member_order = "bysource"
autodoc_typehints = "none"  # the numpydoc Parameters sections say the types
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
myst_heading_anchors = 3
suppress_warnings = ["myst.xref_missing"]  # links to repository files outside the docs tree
nitpicky = False
