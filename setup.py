"""Package metadata, read by pip and by colcon (ament_python) alike.

`pip install .` also lays out what `ros2 run snake_control <exe>` looks for: the ament index
marker, package.xml and one launcher per executable under lib/snake_control/.
"""

from glob import glob
from pathlib import Path

from setuptools import find_packages, setup

PACKAGE = "snake_control"
EXECUTABLES = ["gait", "bridge", "sim", "bringup", "valve_check", "campaign", "tracker"]
#: The firmware image, shipped when it was built (`make -C firmware`) before the install;
#: snake_control.resources.firmware_elf() finds it in share/snake_control/firmware/.
FIRMWARE_ELF = sorted(glob("firmware/build/snake_firmware.elf"))
#: The ITV2010 build, shipped likewise when built (`make -C firmware REGULATOR=itv2010`).
FIRMWARE_ELF_ITV2010 = sorted(glob("firmware/build-itv2010/snake_firmware.elf"))
#: The firmware and simavr harness sources, so snake-virtual-uno can build what is not shipped
#: (into a cache directory) from an install.
FIRMWARE_SOURCES = [
    ("firmware", ["firmware/Makefile", "firmware/PROTOCOL.md", "firmware/WIRING.md"]),
    ("firmware/snake_firmware", sorted(glob("firmware/snake_firmware/*"))),
    ("firmware/harness", sorted(glob("firmware/harness/*.c"))),
]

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
        # `snake-sim sensitivity`: Morris and Sobol sampling and analysis
        "SALib>=1.4.7",
        # snake-campaign's rosbag2 (MCAP) bags; mcap reads them back in the tests
        "rosbags>=0.10",
    ],
    extras_require={
        # Only for machines without ROS 2 from apt: the Jazzy wheels from PyPI.
        "ros": ["ros-jazzy-rclpy[fastrtps]", "ros-jazzy-common-interfaces"],
        # `--scheduler ADDRESS`: sweeps, fits and sensitivity studies on a Dask cluster
        "cluster": ["dask[distributed]>=2024.1"],
        # pytest-timeout: a per-test timeout (pyproject.toml); pytest-xdist: the parallel run of
        # scripts/test; cobs: the COBS oracle of the tests
        "test": ["pytest>=7", "pytest-timeout>=2.1", "pytest-xdist>=3.5", "hypothesis>=6",
                 "cobs>=1.2", "ruff>=0.5", "mypy>=1.8", "types-PyYAML", "mcap>=1.1"],
        # Only for benchmarks/bench_simulator.py: the side-by-side speed ratio against MuJoCo.
        "bench": ["mujoco>=3.2"],
        # snake-track and the tracker node: ArUco marker detection (cv2.aruco.ArucoDetector)
        "vision": ["opencv-contrib-python-headless>=4.7"],
    },
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", sorted(glob("config/*.yaml"))),
        (f"lib/{PACKAGE}", [f"scripts/ros2run/{name}" for name in EXECUTABLES]),
        *([(f"share/{PACKAGE}/firmware", FIRMWARE_ELF)] if FIRMWARE_ELF else []),
        *([(f"share/{PACKAGE}/firmware/build-itv2010", FIRMWARE_ELF_ITV2010)]
          if FIRMWARE_ELF_ITV2010 else []),
        *[(f"share/{PACKAGE}/{where}", files) for where, files in FIRMWARE_SOURCES],
    ],
    entry_points={
        "console_scripts": [
            "snake-sim = snake_sim.cli:main",
            "snake-gait = snake_control.executables:gait",
            "snake-bridge = snake_control.executables:bridge",
            "snake-sim-node = snake_control.executables:sim",
            "snake-bringup = snake_control.executables:bringup",
            "snake-valve-check = snake_control.executables:valve_check",
            "snake-virtual-uno = snake_control.hardware.virtual_uno:main",
            "snake-campaign = snake_control.executables:campaign",
            "snake-track = snake_control.tracking.cli:main",
            "snake-tracker = snake_control.executables:tracker",
        ],
    },
    zip_safe=False,
)
