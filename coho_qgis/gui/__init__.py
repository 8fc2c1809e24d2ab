"""COHO's dock widget: the Processing tools in a panel, run in the background."""
