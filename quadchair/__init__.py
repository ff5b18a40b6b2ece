"""quadchair: a transformable quadruped wheelchair that learns stairs in MJX."""

from quadchair import compat as _compat

_compat.install()

__version__ = "0.1.0"
