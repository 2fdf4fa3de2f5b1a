"""DecoMARL: `pip install -e .` makes `import decomarl` work from anywhere (the package is src/)."""
from setuptools import find_packages, setup

# every folder of src/ with an __init__.py, so that a new subpackage cannot be left out
PACKAGES = ["decomarl"] + [f"decomarl.{p}" for p in find_packages("src")]

EXTRAS = {
    "plots": ["matplotlib>=3.7"],  # python -m decomarl.studies.plot
    "render": ["imageio>=2.28"],  # python -m decomarl.studies.render (GIFs)
    "sql": ["SQLAlchemy>=2.0", "psycopg2-binary"],  # observers=[file,sql]
    "mongo": ["pymongo"],  # observers=[file,mongo]
    "wandb": ["wandb>=0.19"],  # observers=[file,wandb]
    "slurm": ["submitit>=1.5"],  # python -m decomarl.studies.sweep --backend slurm
    "ray": ["ray[default]>=2.9"],  # python -m decomarl.studies.sweep --backend ray
}
# the tests exercise every extra (and mongomock stands in for a MongoDB server)
EXTRAS["test"] = ["pytest", "mongomock", *sorted({dep for deps in EXTRAS.values() for dep in deps})]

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
    extras_require=EXTRAS,
)
