"""DecoMARL: `pip install -e .` makes `import decomarl` work from anywhere (the package is src/)."""
from setuptools import find_packages, setup

# every folder of src/ with an __init__.py, so that a new subpackage cannot be left out
PACKAGES = ["decomarl"] + [f"decomarl.{p}" for p in find_packages("src")]

setup(
    name="decomarl",
    version="0.1.0",
    description="Cooperative MARL for tasks whose large action is split among agents",
    packages=PACKAGES,
    package_dir={"decomarl": "src"},
    package_data={"decomarl": ["config/**/*.yaml"]},
    python_requires=">=3.10",
    install_requires=[
        "torch==2.13.0",
        "setuptools<82",
        "numpy",
        "pettingzoo[butterfly,sisl]>=1.24",  # sisl: Box2D and SciPy for multiwalker (wheels)
        "gymnasium>=1.0",
        "gymnasium-robotics>=1.3",
        "mujoco>=3.0",
        "sacred>=0.8.4",
        "pyyaml",
        "tensorboard",
        "tqdm",
    ],
    extras_require={"test": ["pytest"], "plot": ["matplotlib", "imageio"]},
)
