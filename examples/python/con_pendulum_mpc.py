"""A RealAIGym leaderboard entry for pendulum-mpc's NMPC controller.

Copy this file into a leaderboard folder of RealAIGym's double_pendulum repository (next to its
``sim_parameters.py``), with ``pip install ./examples/python`` done in the same environment; the
leaderboard scripts then import ``controller`` (and ``name``, ``leaderboard_config``) from it like
any other ``con_*.py`` entry. Outside a leaderboard folder it builds the pendubot controller.
"""

from pendulum_mpc.realaigym import MpcController

try:
    # The leaderboard folder's settings: which robot the entry is run on.
    from sim_parameters import robot
except ImportError:
    robot = "pendubot"

name = "pendulum_mpc"
leaderboard_config = {
    "csv_path": name + "/sim_swingup.csv",
    "name": name,
    "simple_name": "pendulum-mpc NMPC",
    "short_description": "Code-generated NMPC (SQP-RTI / SQP) in Rust, called in process through PyO3.",
    "readme_path": f"readmes/{name}.md",
    "username": "pendulum-mpc",
}

# Our tuned preset for the robot; pass config={...} (any subset of `pendulum-mpc --print-config`)
# or config="path/to/options.toml" to change options.
controller = MpcController(robot=robot, preset="tuned")
controller.init()
