"""ament_python build of cpt_predictor (also installable with pip)."""

from glob import glob

from setuptools import find_packages, setup

package_name = "cpt_predictor"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", glob("config/*.yaml")),
        ("share/" + package_name + "/launch", glob("launch/*.launch.xml") + glob("launch/*.launch.py")),
        ("share/" + package_name + "/schema", glob("schema/*.schema.json")),
    ],
    install_requires=[
        "setuptools", "numpy", "scipy", "casadi", "numba", "PyYAML", "lanelet2", "rosbags", "tqdm", "matplotlib",
    ],
    extras_require={"distributed": ["distributed", "dask"]},
    zip_safe=False,  # numba caches the compiled solver kernel next to its module
    maintainer="cpt_predictor maintainers",
    maintainer_email="cpt-predictor@example.com",
    description="CPT pass/yield prediction for human drivers at conflict points (ROS 2 Jazzy).",
    license="BSD-3-Clause",
    python_requires=">=3.10",
    entry_points={
        "console_scripts": [
            "cpt-predictor = cpt_predictor.cli:main",
            "cpt_predictor_node = cpt_predictor.ros.node:main",
        ],
    },
)
