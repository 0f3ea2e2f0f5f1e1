"""Build the Cython extensions of the estimator (estimator/_core); metadata lives in pyproject.toml."""

import numpy
from Cython.Build import cythonize
from setuptools import Extension, setup

extensions = [
    Extension(
        f"estimator._core.{name}",
        [f"estimator/_core/{name}.pyx"],
        include_dirs=[numpy.get_include()],
        extra_compile_args=["-O3"],
        define_macros=[("NPY_NO_DEPRECATED_API", "NPY_1_7_API_VERSION")],
    )
    for name in ("fields", "model", "solver", "tracker")
]

setup(ext_modules=cythonize(extensions, language_level=3))
