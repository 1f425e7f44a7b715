"""Problem plugins for :mod:`ptr`: toy problems with known optima, the problem zoo
(families written the way a newcomer would write them, each with an independently
certified optimum: ``problems/zoo.py`` lists them), and the UGV + multi-UAV
monitoring mission. Each toy problem or zoo family is one module; each registers
its factory with the ``ptr`` registry (see ``pyproject.toml``)."""
