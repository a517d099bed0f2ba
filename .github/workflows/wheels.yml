# Wheels and the sdist.  cibuildwheel reads its configuration from pyproject.toml
# ([tool.cibuildwheel]: the Pythons, the architectures, the codec required, the tests run
# against each installed wheel); this file only gives it the machines.  The sdist is built and
# then installed from itself, so that a file missing from it shows here.
name: wheels

on:
  push:
    tags: ["v*"]
  pull_request:
    paths:
      - "c3dxr/_records/_framecodec.c"
      - "setup.py"
      - "pyproject.toml"
      - ".github/workflows/wheels.yml"
  workflow_dispatch:

permissions:
  contents: read

jobs:
  wheels:
    name: wheels on ${{ matrix.os }}
    runs-on: ${{ matrix.os }}
    strategy:
      fail-fast: false
      matrix:
        # each runner builds its own architecture (CIBW_ARCHS: native), no emulation: Linux
        # x86_64 and aarch64, macOS arm64 and x86_64, Windows AMD64 (the archs in pyproject.toml)
        os: [ubuntu-24.04, ubuntu-24.04-arm, macos-15, macos-15-intel, windows-2025]
    steps:
      - uses: actions/checkout@v4
      - uses: pypa/cibuildwheel@v4.3.5
        env:
          CIBW_ARCHS: native
      - uses: actions/upload-artifact@v4
        with:
          name: wheels-${{ matrix.os }}
          path: wheelhouse/*.whl

  sdist:
    name: sdist
    runs-on: ubuntu-latest
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: "3.12"
      - name: Build the sdist
        run: |
          python -m pip install build
          python -m build --sdist
      - name: Install it and run the tests against it
        shell: bash
        run: |
          python -m venv /tmp/sdist-venv
          C3DXR_REQUIRE_FRAMECODEC=1 /tmp/sdist-venv/bin/python -m pip install "$(ls dist/*.tar.gz)[test]"
          cd /tmp && /tmp/sdist-venv/bin/python -m c3dxr doctor --require-codec
          /tmp/sdist-venv/bin/python -m pytest -q --import-mode=append -p no:cacheprovider "$GITHUB_WORKSPACE/tests"
      - uses: actions/upload-artifact@v4
        with:
          name: sdist
          path: dist/*.tar.gz
