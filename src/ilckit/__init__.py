"""ilckit: iterative learning control for robot manipulators."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("ilckit")
except PackageNotFoundError:  # running from a source tree
    __version__ = "0.0.0+source"
