"""Maintainer tools (not part of the public API): notebook outputs."""
