"""The package version, in one small module that imports nothing (so that contin's own modules
never import the package front, ``contin/__init__.py``)."""

__version__ = "0.1.0"
