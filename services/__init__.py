"""kagami: a person in front of ordinary cameras, mirrored into a virtual room (Yonemoto & Taniguchi 2002)."""
__version__ = "0.1.0"
