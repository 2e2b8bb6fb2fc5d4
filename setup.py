"""Build of robolang's one optional compiled module, the servo loop (README.md, "Set-up").

Everything else is in pyproject.toml. ``robolang.control._servoloop`` is built when a C
compiler and Python's headers are there; when the build fails the install still succeeds
and :class:`robolang.control.servo.ServoLoop` runs its Python loop (the same numbers, slower).
"""

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext


class BuildExt(build_ext):
    """``build_ext`` that compiles without floating-point contraction.

    A fused multiply-add rounds once where the Python loop rounds twice: the compiled loop
    must make every rounding the Python loop makes (robolang/control/_servoloop.c).
    """

    def build_extension(self, ext):
        if self.compiler.compiler_type in ("unix", "cygwin", "mingw32"):
            ext.extra_compile_args = ["-ffp-contract=off", "-fno-fast-math"]
        super().build_extension(ext)


setup(
    ext_modules=[Extension("robolang.control._servoloop",
                           sources=["robolang/control/_servoloop.c"],
                           optional=True)],
    cmdclass={"build_ext": BuildExt},
)
