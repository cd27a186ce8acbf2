"""relink's compiled parts: the `fast` field backend's kernel (agent/_fmm.c), the descent of
a path on a field (agent/_descent.c), the line of sight walk (protocol/_los.c) and the
lidar's beams (protocol/_lidar.c). Everything else is declared in pyproject.toml."""

from setuptools import Extension, setup

# -ffp-contract=off: the arithmetic as written (no fused multiply-add), so a field or a line of
# sight is the same to the last bit on every machine, and the walk the same as Python's
FLAGS = ["-O2", "-ffp-contract=off"]

setup(
    ext_modules=[
        Extension("agent._fmm", ["agent/_fmm.c"], extra_compile_args=FLAGS),
        Extension("agent._descent", ["agent/_descent.c"], extra_compile_args=FLAGS),
        Extension("protocol._los", ["protocol/_los.c"], extra_compile_args=FLAGS),
        Extension("protocol._lidar", ["protocol/_lidar.c"], extra_compile_args=FLAGS),
    ]
)
