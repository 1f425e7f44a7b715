"""Problem plugins for :mod:`ptr`: toy problems with known optima, and the
UGV + multi-UAV monitoring mission. Each toy problem is one module; each
registers its factory with the ``ptr`` registry (see ``pyproject.toml``)."""
