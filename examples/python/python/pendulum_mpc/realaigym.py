"""Our NMPC controller as a RealAIGym ``double_pendulum`` controller.

:class:`MpcController` subclasses
``double_pendulum.controller.abstract_controller.AbstractController`` when the ``double_pendulum``
package is importable, so that RealAIGym's ``Simulator`` and leaderboard scripts drive it like
any of their controllers (``init()``, ``reset()``, ``get_control_output(x, t)``, ``get_forecast()``,
with the base class's filters and compensations). Without ``double_pendulum`` it is a plain class
with the same methods (``HAS_DOUBLE_PENDULUM`` tells which).
"""

from ._native import Controller

try:
    from double_pendulum.controller.abstract_controller import AbstractController as _Base

    HAS_DOUBLE_PENDULUM = True
except ImportError:  # double_pendulum is not on PyPI: duck typing instead
    _Base = object
    HAS_DOUBLE_PENDULUM = False

__all__ = ["MpcController", "HAS_DOUBLE_PENDULUM"]


class MpcController(_Base):
    """The NMPC controller of ``robot`` ("pendubot" or "acrobot").

    ``preset`` ("tuned" or "seed"), ``config`` (None, a dict of options or the path of a TOML
    file) and ``solver`` ("sqp", "sqp-rti", "ddp") are those of :class:`pendulum_mpc.Controller`;
    an invalid option raises ValueError naming it.

    Each ``get_control_output_(x, t)`` runs the feedback and then, before returning, the RTI
    preparation for the next call, as ``pendulum-mpc serve`` does after answering a line (in a
    simulation the torque is used only after the call returns, so this costs no control delay).
    With ``prepare_after_output=False`` the preparation is left to the next call instead.
    """

    def __init__(self, robot="pendubot", preset="tuned", config=None, solver=None,
                 prepare_after_output=True):
        if _Base is not object:
            super().__init__()
        self.controller = Controller(robot=robot, preset=preset, config=config, solver=solver)
        self.prepare_after_output = prepare_after_output

    def init_(self):
        """Called by ``init()`` before a run: start from a fresh controller."""
        self.controller.reset()

    def reset_(self):
        """Called by ``reset()``: forget warm starts and held torques."""
        self.controller.reset()

    def get_control_output_(self, x, t=None):
        """Torque ``[u1, u2]`` (N m) for the state ``x = [q1, q2, dq1, dq2]`` at time ``t`` (s).

        ``t`` is required: the controller solves on its own cycle (``mpc_cycle_dt``) and detects
        jumps (a competition reset) from the time stamps.
        """
        if t is None:
            raise ValueError("MpcController needs the time t (s) of each measurement")
        u = self.controller.control(x, float(t))
        if self.prepare_after_output:
            self.controller.prepare()
        return u

    def get_forecast(self):
        """The prediction of the last solve as RealAIGym's ``(T, X, U)``: node times (N+1,),
        states (N+1, 4) and torques (N, 2); three empty lists before the first solve."""
        p = self.controller.prediction()
        if p is None:
            return [], [], []
        return p["t"], p["x"], p["u"]

    @property
    def last_status(self):
        """The runtime's status of the last call, e.g. "Solved(Success)" or "Held"."""
        return self.controller.last_status

    @property
    def options(self):
        """The options in force, as a dict."""
        return self.controller.options

    def save_(self, save_dir):
        """Called by ``save()``: write the options in force to ``save_dir/pendulum_mpc_options.toml``
        (loadable again as ``config``)."""
        import os

        path = os.path.join(save_dir, "pendulum_mpc_options.toml")
        with open(path, "w") as f:
            f.write(self.controller.options_toml)

