"""Stand-in for double_pendulum.controller.abstract_controller (see ../../README.md)."""

from abc import ABC, abstractmethod

import numpy as np


class AbstractController(ABC):
    """The base of RealAIGym controllers, reduced to its contract.

    - ``get_control_output(x, t)``: what the Simulator calls every step; logs ``x``, filters it
      (identity here), calls ``get_control_output_(x_filtered, t)``, takes the result as a float
      array, adds the friction and gravity compensation torques (zero here) in place, logs ``u``.
    - ``init()``: resets the logs, then calls ``init_()``; ``reset()`` calls ``reset_()``.
    - ``get_forecast()`` and ``get_init_trajectory()``: ``(T, X, U)``, empty by default.
    - ``save(save_dir)`` calls ``save_(save_dir)``.
    """

    def __init__(self):
        self.x_hist = []
        self.x_filt_hist = []
        self.u_hist = [[0.0, 0.0]]
        self.u_fric_hist = []
        self.u_grav_hist = []
        self.calls = {"init_": 0, "reset_": 0, "save_": 0}

    @abstractmethod
    def get_control_output_(self, x, t=None):
        """The controller's torque for the (filtered) state x at time t."""

    def get_control_output(self, x, t=None):
        self.x_hist.append(x)
        y = np.copy(x)
        self.x_filt_hist.append(y)
        u = np.asarray(self.get_control_output_(y, t))
        u_fric = np.zeros(2)
        self.u_fric_hist.append(u_fric)
        u += u_fric  # in place, as the real base class does: u must be a float array
        u_grav = np.zeros(2)
        self.u_grav_hist.append(u_grav)
        u += u_grav
        self.u_hist.append(u)
        return u

    def init_(self):
        pass

    def init(self):
        self.x_hist = []
        self.u_hist = [[0.0, 0.0]]
        self.u_fric_hist = []
        self.u_grav_hist = []
        self.calls["init_"] += 1
        self.init_()

    def reset_(self):
        pass

    def reset(self):
        self.calls["reset_"] += 1
        self.reset_()

    def save_(self, save_dir):
        pass

    def save(self, save_dir):
        self.calls["save_"] += 1
        self.save_(save_dir)

    def get_forecast(self):
        return [], [], []

    def get_init_trajectory(self):
        return [], [], []
