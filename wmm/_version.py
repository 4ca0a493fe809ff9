"""The installed version of wmm."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("wmm")
except PackageNotFoundError:  # a source tree that is not installed
    __version__ = "0.0.0+unknown"
