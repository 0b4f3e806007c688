"""Tabs of the console's control panel, one module per tab."""
