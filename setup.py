"""Build of the optional C extension ``pps3_pin.codegen.native``: the closed-form kernel compiled.

Everything else is declared in ``pyproject.toml``. The extension's source,
``pps3_pin/codegen/native.c``, is generated from the kernel's trace and committed
(``python -m pps3_pin.codegen.extension > pps3_pin/codegen/native.c``), so the build needs no
Python-side generation step, only numpy's headers (a build requirement). It is compiled with
``-O3 -ffp-contract=off -fno-math-errno`` and never ``-ffast-math``: no fused multiply-add, IEEE 754
semantics kept, hence results bitwise equal to the numpy kernel (``-fno-math-errno`` only stops
``sqrt`` from setting ``errno``, which lets its loops vectorise); ``-pthread`` for the threads large
batches are split over. Without a working C compiler the
build of the extension fails, setuptools warns, and the install goes on: the numpy kernel runs.
"""

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext

#: compiler flags by compiler type (others: none added)
FLAGS = {
    "unix": ["-O3", "-ffp-contract=off", "-fno-math-errno", "-pthread", "-g0"],
    "msvc": ["/O2", "/fp:precise"],
}
#: linker flags by compiler type
LINK_FLAGS = {"unix": ["-pthread"]}


class BuildExtension(build_ext):
    """``build_ext`` adding :data:`FLAGS` and :data:`LINK_FLAGS` for the compiler in use and numpy's include folder."""

    def build_extensions(self):
        import numpy

        flags = FLAGS.get(self.compiler.compiler_type, [])
        link = LINK_FLAGS.get(self.compiler.compiler_type, [])
        for ext in self.extensions:
            ext.extra_compile_args = [*ext.extra_compile_args, *flags]
            ext.extra_link_args = [*ext.extra_link_args, *link]
            ext.include_dirs = [*ext.include_dirs, numpy.get_include()]
        super().build_extensions()


setup(
    ext_modules=[Extension("pps3_pin.codegen.native", ["pps3_pin/codegen/native.c"], optional=True)],
    cmdclass={"build_ext": BuildExtension},
)
