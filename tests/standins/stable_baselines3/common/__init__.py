"""The stand-in's ``common`` package: only ``logger``."""
