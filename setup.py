from glob import glob

from setuptools import find_packages, setup

PACKAGE = "causal_predict_ros"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test", "bench"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/launch", glob("launch/*.py")),
        (f"share/{PACKAGE}/config", glob("config/*")),
        (f"share/{PACKAGE}/models", glob("models/*")),
    ],
    install_requires=["setuptools", "numpy", "numba"],
    zip_safe=True,
    maintainer="causal_predict_ros developers",
    maintainer_email="dev@causal-predict-ros.invalid",
    description="Pedestrian forecasts with per-neighbour causal effects, and an ORCA crowd simulator "
                "with counterfactual labels.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "causal-predict = causal_predict_ros.cli.main:main",
            "simulator_node = causal_predict_ros.nodes.simulator_node:main",
            "predictor_node = causal_predict_ros.nodes.predictor_node:main",
        ],
    },
)
