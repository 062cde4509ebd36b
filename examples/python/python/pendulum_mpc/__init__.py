"""NMPC for RealAIGym's double pendulum (acrobot / pendubot), from Python.

The controller, the simulator, the competition and the robustness benchmark are the Rust ones of
the ``pendulum-mpc`` command-line tool, called in process:

- :class:`Controller`: the NMPC controller (``control``, ``prepare``, ``reset``, ``options``,
  ``last_status``, ``prediction``, ``stats``).
- :class:`Plant`: the competition plant, stepped from Python.
- :func:`simulate`, :func:`compete`, :func:`robustness`: the CLI's ``swingup``, ``compete`` and
  ``robustness`` runs; ``compete`` and ``robustness`` return the dicts that ``--json`` prints.
- :mod:`pendulum_mpc.realaigym`: the controller as a ``double_pendulum`` ``AbstractController``.
"""

from ._native import Controller, Plant, __version__, compete, robustness, simulate

__all__ = ["Controller", "Plant", "compete", "robustness", "simulate", "__version__"]
