"""relink's compiled parts, the inner loops of planning and sensing: the field backends' marches
(`fast`: agent/_fmm.c; `skfmm`: scikit-fmm's march ported, agent/_skfmm.c), a path's descent on
a field (agent/_descent.c), the free regions of a grid (agent/_regions.c), the fewest robots a
chain needs (agent/_hops.c), Alg. 1's relay goals (agent/_relays.c), line of sight
(protocol/_los.c, the walk in protocol/_supercover.h) and the lidar's beams (protocol/_lidar.c).
Everything else is declared in pyproject.toml."""

from setuptools import Extension, setup

# -ffp-contract=off: the arithmetic as written (no fused multiply-add), so a field or a line of
# sight is the same to the last bit on every machine, and the walk the same as Python's
FLAGS = ["-O2", "-ffp-contract=off"]
WALK = ["protocol/_supercover.h"]
MARCH = [*FLAGS, "-O3"]  # the march gains a quarter from -O3 (same values); the others nothing

setup(
    ext_modules=[
        Extension("agent._fmm", ["agent/_fmm.c"], extra_compile_args=MARCH),
        Extension("agent._skfmm", ["agent/_skfmm.c"], extra_compile_args=MARCH),
        Extension("agent._descent", ["agent/_descent.c"], extra_compile_args=FLAGS),
        Extension("agent._regions", ["agent/_regions.c"], extra_compile_args=FLAGS),
        Extension("agent._hops", ["agent/_hops.c"], extra_compile_args=FLAGS, depends=WALK),
        Extension("agent._relays", ["agent/_relays.c"], extra_compile_args=FLAGS, depends=WALK),
        Extension("protocol._los", ["protocol/_los.c"], extra_compile_args=FLAGS, depends=WALK),
        Extension("protocol._lidar", ["protocol/_lidar.c"], extra_compile_args=FLAGS),
    ]
)
