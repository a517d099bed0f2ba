"""The build of c3dxr's compiled frame codec (``c3dxr/_records/_framecodec.c``).

Everything else about the package is declared in ``pyproject.toml``; this file only adds the
extension and the flags each compiler gets, which a static declaration cannot choose:

* GCC and Clang (setuptools' ``unix`` and ``mingw32`` compilers): ``-O3`` for vectorised
  loops, ``-fno-trapping-math`` (no floating-point flag is read, so the loops may be
  vectorised freely) and ``-ffp-contract=off`` (no fused multiply-add: numpy rounds each step,
  and the codec must give numpy's results bit for bit);
* MSVC: ``/O2`` and ``/fp:precise`` (which never contracts).

The codec is optional: where it cannot be built the install goes on and c3dxr decodes with
its numpy code (``c3dxr.show_versions()`` says which one runs).  ``C3DXR_REQUIRE_FRAMECODEC=1``
makes a failed build fail the install, as the wheel builds do.  Extra flags for a test build
(``-DC3DXR_SCALAR``, sanitizers) come in through the usual ``CFLAGS`` / ``LDFLAGS``.
"""

from __future__ import annotations

import os

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext

COMPILER_FLAGS = {
    "unix": ["-O3", "-fno-trapping-math", "-ffp-contract=off"],
    "mingw32": ["-O3", "-fno-trapping-math", "-ffp-contract=off"],
    "msvc": ["/O2", "/fp:precise"],
}


class BuildFrameCodec(build_ext):
    """``build_ext`` that gives each extension the flags of the compiler in use."""

    def build_extensions(self) -> None:
        flags = COMPILER_FLAGS.get(self.compiler.compiler_type, [])
        for extension in self.extensions:
            extension.extra_compile_args = [*flags, *extension.extra_compile_args]
        super().build_extensions()


setup(
    ext_modules=[
        Extension(
            "c3dxr._records._framecodec",
            sources=["c3dxr/_records/_framecodec.c"],
            optional=os.environ.get("C3DXR_REQUIRE_FRAMECODEC", "") in ("", "0"),
        )
    ],
    cmdclass={"build_ext": BuildFrameCodec},
)
