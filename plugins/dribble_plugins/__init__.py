"""The built-in plugins of dribble, registered through the ``dribble.plugins`` entry point.

Importing this package registers: simulators ``kinematic``, ``physics``; learners
``decentralized``, ``rl_flc``, ``source_only``, ``centralized``; q_init ``pessimistic``, ``zeros``, ``optimistic``; transfer
``none``, ``cosh``, ``nash``; source ``best``, ``fast``, ``slow``; transfer ``ppr`` (probabilistic policy reuse).
"""
from . import q_inits, sources, transfers  # noqa: F401
from .learners import centralized, decentralized  # noqa: F401
from . import ppr  # noqa: F401
from .simulators import kinematic  # noqa: F401
from .simulators import physics  # noqa: F401
