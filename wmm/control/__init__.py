"""The controller interface the loop calls; the laws themselves live in ``controllers``."""

from wmm.control.controller import Controller

__all__ = ["Controller"]
