"""Package metadata, read by pip and by colcon (ament_python) alike.

`pip install .` also lays out what `ros2 run snake_control <exe>` looks for: the ament index
marker, package.xml and one launcher per executable under lib/snake_control/.
"""

from glob import glob
from pathlib import Path

from setuptools import find_packages, setup

PACKAGE = "snake_control"
EXECUTABLES = ["gait", "bridge", "sim", "bringup"]

setup(
    name=PACKAGE,
    version="0.1.0",
    description="ROS 2 stack and simulator for a three-segment pneumatic soft snake robot",
    long_description=Path("README.md").read_text(encoding="utf-8"),
    long_description_content_type="text/markdown",
    license="Apache-2.0",
    maintainer="Soft snake maintainers",
    maintainer_email="maintainers@soft-snake.dev",
    packages=find_packages(include=["snake_control*", "snake_sim*", "snake_msgs_py*"]),
    package_data={"snake_sim": ["py.typed"], "snake_control": ["py.typed"],
                  "snake_msgs_py": ["py.typed"]},
    python_requires=">=3.10,<3.14",
    install_requires=[
        "numpy>=1.24",
        "scipy>=1.10",
        "numba>=0.59",
        "pyyaml>=6",
        "matplotlib>=3.6",
        "pyserial>=3.5",
    ],
    extras_require={
        # Only for machines without ROS 2 from apt: the Jazzy wheels from PyPI.
        "ros": ["ros-jazzy-rclpy[fastrtps]", "ros-jazzy-common-interfaces"],
        # pytest-timeout: a per-test timeout (pyproject.toml); cobs: the COBS oracle of the tests
        "test": ["pytest>=7", "pytest-timeout>=2.1", "hypothesis>=6", "cobs>=1.2", "ruff>=0.5",
                 "mypy>=1.8", "types-PyYAML"],
    },
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", sorted(glob("config/*.yaml"))),
        (f"lib/{PACKAGE}", [f"scripts/ros2run/{name}" for name in EXECUTABLES]),
    ],
    entry_points={
        "console_scripts": [
            "snake-sim = snake_sim.cli:main",
            "snake-gait = snake_control.executables:gait",
            "snake-bridge = snake_control.executables:bridge",
            "snake-sim-node = snake_control.executables:sim",
            "snake-bringup = snake_control.executables:bringup",
        ],
    },
    zip_safe=False,
)
